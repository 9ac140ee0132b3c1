"""bottleflip executive: the throw state machine (`throw_sequence`), its two
backends (ROS services in `executive_node`, in-process in `inprocess_backend`)
and campaign records (`campaign`)."""
