"""What a pool worker holds, asked from inside it; stdlib only, so that importing it adds nothing."""

from __future__ import annotations

import re
import sys
from pathlib import Path


def loaded_modules() -> tuple[list[str], int]:
    """(the modules this process imported, its peak RSS in bytes, VmHWM)."""
    peak = int(re.search(r"VmHWM:\s+(\d+)", Path("/proc/self/status").read_text()).group(1)) * 1024
    return sorted(sys.modules), peak
