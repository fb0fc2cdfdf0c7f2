"""``make demo``'s summary puts the Lite next to the spline: parameters, flash and time per frame."""

from __future__ import annotations

from travkan_codegen.commands.demo import _frame_summary


def test_summary_shows_lite_beside_spline_with_the_speed_target():
    rows = {"spline C": {"params": 39432, "flash": 731_340, "ms": 0.85},
            "lite C": {"params": 385, "flash": 5_120, "ms": 0.29},
            "torch KAN": {"params": 39432, "flash": 180_000, "ms": 14.5}}
    lines = _frame_summary(rows)
    spline, lite, torch = (next(ln for ln in lines if ln.startswith(k)) for k in rows)
    assert spline.split()[2:] == ["39,432", "714.2", "kB", "0.850"]
    assert lite.split()[2:] == ["385", "5.0", "kB", "0.290"]
    assert torch.split()[2:] == ["39,432", "—", "14.500"]
    assert lines[-1] == "lite C is 2.9x the speed of spline C (target >= 8x: NOT met); spline C is 17x torch"
    rows["lite C"]["ms"] = 7.4
    assert _frame_summary(rows)[-1].startswith("lite C is 0.11x the speed of spline C (target >= 8x: NOT met)")
    rows["lite C"]["ms"] = 0.005
    assert _frame_summary(rows)[-1].startswith("lite C is 170x the speed of spline C (target >= 8x: met)")
