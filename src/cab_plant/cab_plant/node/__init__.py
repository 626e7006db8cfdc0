"""plant_node, the ROS adapter of the truck model: `main` (the node: parameters, topics, timers,
start-up, /diagnostics), `lockstep` and `realtime` (how a step is triggered, no rclpy) on
`stepper` (what both share), `params`, `io` (messages out, input checks), `road` (the road
samples by step), `cdr` (CDR byte templates and decoding)."""
