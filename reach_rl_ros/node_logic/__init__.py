"""The nodes' behaviour without ROS: what the learner and coach nodes decide, testable and
benchmarkable without rclpy."""
