"""Trajectory and registration metrics as the field's tools define them (docs/design.md, Sec. 19): the KITTI and TUM
readers (`io`), timestamp association (`associate`), alignment in evo's modes solved by any registered estimator
(`alignment`), the absolute and relative pose errors (`ape_rpe`), the KITTI odometry drift (`kitti`) and RRE, RTE
and registration recall (`registration_metrics`)."""
