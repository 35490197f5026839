"""rigidbench: a benchmark suite for closed-form 3-D rigid transform estimators.

`rigidbench.estimators` (the estimators, their registry and conformance kit) and `rigidbench.experiments` (the
experiments, the report and the command line) live at the repository's top level as `estimators/` and
`experiments/`; setup.py installs them under this name (docs/design.md, Sec. 1).
"""
