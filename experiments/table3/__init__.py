"""The Table 3 protocol that several kinds follow (monte-carlo, readings, geometry-sensitivity, historical-svd):
its settings and draws, the aggregates' statistics, their first-order prediction, the protocol's limits, and the
report's words for them (docs/design.md, Sec. 15). Nothing here imports a kind."""
