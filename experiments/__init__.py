"""rigidbench experiments: configs, scenes, the runner, result files and the replication report."""
