"""bottleflip executive: the throw state machine (`throw_sequence`), the step
logic both backends share (`throw_steps`), its two backends (ROS services in
`ros_backend`, driven by `executive_node`; in-process in `inprocess_backend`)
and campaign records (`campaign`)."""
