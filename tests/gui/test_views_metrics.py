"""MetricsPanel: values formatted with units, tooltips carry the definitions, rows follow the dict."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mofusion_gui.views.metrics_panel import MetricsPanel, format_value

pytestmark = pytest.mark.gui

METRICS = {
    "BAS (FACT)": (0.25312, "", "Beat Alignment Score, FACT definition: mean over motion beats of "
                                 "exp(-d^2 / 2 sigma^2), d = distance to the nearest music beat"),
    "BAS (Bailando)": (0.2411, "", "Bailando definition: smoothed speed, mean over music beats"),
    "foot skating": (0.0312, "m/s", "mean horizontal speed of feet in contact with the floor"),
    "PFC": (1.07, "", "physical foot contact score (EDGE)"),
    "bone-length std": (0.0042, "m", "temporal standard deviation of bone lengths (L_s)"),
    "L/R symmetry": (float("nan"), "m", "mean |BL(left) - BL(right)| over symmetric bone pairs (L_a)"),
}


def test_metrics_show_values_units_and_definitions(qtbot):
    panel = MetricsPanel()
    qtbot.addWidget(panel)
    panel.set_metrics(METRICS)
    assert panel.names() == list(METRICS)
    assert panel.value_text("BAS (FACT)") == "0.2531"
    assert panel.unit_text("foot skating") == "m/s"
    assert panel.value_text("L/R symmetry") == "—"
    assert "Beat Alignment Score" in panel.tooltip("BAS (FACT)")

    panel.set_metrics({"PFC": (0.5, "", "contact"), "frames": (120, "", "length")})
    assert panel.names() == ["PFC", "frames"] and panel.value_text("frames") == "120"
    with pytest.raises(KeyError, match="no metric 'BAS"):
        panel.value_text("BAS (FACT)")
    with pytest.raises(ValueError, match=r"\(value, unit, tooltip\)"):
        panel.set_metrics({"x": 1.0})
    panel.clear()
    assert panel.names() == []


def test_format_value():
    assert format_value(1234.5678) == "1235"
    assert format_value(math.inf) == "—" and format_value(None) == "—"
    assert format_value("n/a") == "n/a" and format_value(True) == "yes"


def test_lengths_have_a_fixed_resolution():
    assert format_value(2.516e-05, "mm") == "0.00"          # float32 noise of a rigid skeleton
    assert format_value(0.0312, "mm") == "0.03" and format_value(-1e-9, "mm") == "0.00"
    assert format_value(12.3456, "cm") == "12.346" and format_value(0.25312, "") == "0.2531"


def test_bone_metrics_are_millimetres_of_the_metre_positions(qtbot):
    """A rigid clip reads 0.00 mm; a bone that stretches by +-1 cm reads its std in mm (core returns metres)."""
    from core.editing.display import motion_metrics
    from core.skeleton import SMPL22
    from core.testing import rest_pose

    rigid = np.repeat(rest_pose(SMPL22)[None], 60, axis=0).astype(np.float32)
    rigid[:, :, 0] += np.linspace(0.0, 1.0, 60, dtype=np.float32)[:, None]     # moves, never deforms
    panel = MetricsPanel()
    qtbot.addWidget(panel)
    panel.set_metrics(motion_metrics(rigid, SMPL22, 30.0, None))
    assert panel.value_text("Bone-length std") == "0.00" and panel.unit_text("Bone-length std") == "mm"
    from core.metrics import symmetry_error
    assert panel.value_text("L/R symmetry") == f"{1000.0 * symmetry_error(rigid, SMPL22):.2f}"   # rest pose's own

    stretched = rigid.copy()
    hand = SMPL22.joint_names.index("left_wrist")
    elbow = SMPL22.parents[hand]
    direction = stretched[:, hand] - stretched[:, elbow]
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    stretched[:, hand] += direction * np.where(np.arange(60) % 2, 0.01, -0.01)[:, None].astype(np.float32)
    m = motion_metrics(stretched, SMPL22, 30.0, None)
    n_bones = len(SMPL22.bones)
    assert m["Bone-length std"][0] == pytest.approx(10.0 / n_bones, rel=1e-3)    # one bone, std 10 mm
    assert m["L/R symmetry"][0] != pytest.approx(1000.0 * symmetry_error(rigid, SMPL22), abs=0.1)
