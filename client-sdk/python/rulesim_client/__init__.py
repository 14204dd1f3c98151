"""rulesim's Python planner client: attach to `rulesim serve --instance NAME` over iceoryx2.

    from rulesim_client import Attachment, wire

    class Keep:
        name = "keep"
        def act(self, snapshot):
            return wire.macro(snapshot, wire.KEEP_0)

    Attachment("demo").run(Keep())
"""

from .client import Attachment, ServerVanished
from . import wire

__all__ = ["Attachment", "ServerVanished", "wire"]
