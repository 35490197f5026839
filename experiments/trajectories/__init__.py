"""Trajectory and registration metrics: readers, association, alignment, APE/RPE, the KITTI drift and recall."""
