#!/usr/bin/env python3
"""Prints the ctypes layout of the wire mirrors as JSON (used by the layout test)."""

import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from rulesim_client import wire  # noqa: E402

print(json.dumps(wire.layout(), sort_keys=True))
