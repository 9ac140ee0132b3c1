"""Test node: publishes a known PoseStamped on /test/pose at 20 Hz."""
import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node


class Talker(Node):
    def __init__(self):
        super().__init__('test_talker')
        self.declare_parameter('x', 1.25)
        self.pub = self.create_publisher(PoseStamped, '/test/pose', 10)
        self.timer = self.create_timer(0.05, self.tick)

    def tick(self):
        m = PoseStamped()
        m.header.frame_id = 'world'
        m.pose.position.x = float(self.get_parameter('x').value)
        m.pose.position.z = -0.5
        m.pose.orientation.w = 1.0
        self.pub.publish(m)


def main():
    rclpy.init()
    node = Talker()
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
