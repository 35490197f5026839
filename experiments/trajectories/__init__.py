"""Trajectory metrics as evo 1.38.1 defines them (docs/design.md, Sec. 19): the KITTI and TUM readers
(`io`), timestamp association (`associate`), alignment in evo's modes solved by any registered estimator
(`alignment`) and the absolute and relative pose errors (`ape_rpe`)."""
