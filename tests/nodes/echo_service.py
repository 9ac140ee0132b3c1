"""Test node: /test/plan_release answers with the request's target echoed."""
import rclpy
from bottleflip_interfaces.srv import PlanRelease
from rclpy.node import Node


class EchoService(Node):
    def __init__(self):
        super().__init__('test_echo_service')
        self.srv = self.create_service(PlanRelease, '/test/plan_release', self.cb)

    def cb(self, req, resp):
        resp.success = req.flips == 1
        resp.message = f'target x={req.target.pose.position.x} frame={req.target.header.frame_id}'
        resp.release.landing_point = req.target.pose.position
        resp.release.flips = req.flips
        resp.solve_time = 0.001
        return resp


def main():
    rclpy.init()
    node = EchoService()
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
