"""rulesim's Python client: planners, control requests and a Gymnasium environment over the
iceoryx2 wire of a `rulesim serve` instance (schemas/WIRE.md).

A planner:

    from rulesim_client import Attachment, wire

    class Keep:
        name = "keep"
        def act(self, snapshot):
            return wire.macro(snapshot, wire.KEEP_0)

    Attachment("demo").run(Keep())

An environment (needs the `[gym]` extra): `from rulesim_client.env import RulesimEnv`. The MCTS
variants as the `rulesim` binary defines them: `rulesim_client.variants`.
"""

from .client import Attachment, ServerVanished
from .control import ControlClient, EpisodeRefused
from . import wire

#: the package version; the wire it speaks is `wire.WIRE_SCHEMA_VERSION`
__version__ = "0.6.0"

__all__ = ["Attachment", "ControlClient", "EpisodeRefused", "ServerVanished", "wire", "__version__"]
