"""The plugin's own tests (a package, so that its test modules never clash with rigidbench's by name)."""
