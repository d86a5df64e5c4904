"""rclpy nodes: thin adapters that convert messages, call the core and publish (docs/NODES.md)."""
