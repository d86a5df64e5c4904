"""The decoded view of a run and its Foxglove WebSocket server and layout (docs/NODES.md, Live
view): `ViewBuilder` (named fields from the run's messages), `FoxgloveView` (the server),
`layout` (the shipped Foxglove/Lichtblick layout). Imports no rclpy."""
