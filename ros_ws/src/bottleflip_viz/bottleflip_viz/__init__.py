"""What a throw looks like: the scene as plain shapes (scene_content), as
visualization_msgs/MarkerArray (viz_node) and in a browser (browser_view)."""
