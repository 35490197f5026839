"""The report's words for the Table 3 protocol, shared by the sections of the kinds that follow it."""

LABELS = {"x": "x", "y": "y", "z": "z", "theta_deg": "theta (deg)"}
"""Each parameter of `protocol.PARAMETERS` as a table's heading says it."""
NOT_ATTAINABLE = 1e-3
"""A published value the stated aggregation reaches with probability below this, even with every point set at
the limit of the protocol, is called not attainable (docs/design.md, Sec. 15)."""
