"""A planner to copy: change `act`, start `rulesim serve --instance demo`, run this file, then
`rulesim episode --instance demo --scenario scenarios/hand/hand_03_zipper.toml`."""
from rulesim_client import Attachment, wire


class MyPlanner:
    name = "my-planner"  # reported in results and recordings

    def act(self, s: wire.Snapshot) -> wire.Action:  # s.ego, wire.others(s), s.violations
        if s.ego.v > 15.0:
            return wire.macro(s, wire.KEEP_MINUS_2)  # or wire.raw(s, accel, steer)
        return wire.macro(s, wire.GAP_KEEPING)  # an exception gives the episode up


if __name__ == "__main__":
    Attachment("demo").run(MyPlanner())
