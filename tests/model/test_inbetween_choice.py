"""The most likely in-between is chosen on the request's own keys: each inner key left out and predicted from
the others by the in-betweener, the Hermite curve and linear interpolation; the best of them joins the keys."""
from __future__ import annotations

import numpy as np
import torch

from core.inbetweening import held_out_errors, most_likely
from core.model.inbetweener import Inbetweener, InbetweenerConfig
from core.motion_repr import Normalizer, positions_to_features
from core.testing import rest_pose

KEYS = np.zeros(61, dtype=bool)
KEYS[::10] = True


def _net(bias: float = 0.0):
    net = Inbetweener(InbetweenerConfig(n_features=66, width=8, dilations=(1,)))
    with torch.no_grad():
        net.out[-1].bias.fill_(bias)
    return net.eval()


def _motion(track):
    p = np.repeat(rest_pose()[None], track.shape[0], axis=0).astype(np.float64)
    p[..., 0] += track[:, None]
    return positions_to_features(p)


NORM = Normalizer(np.zeros(66), np.full(66, 0.1))


def test_a_zigzag_between_keys_is_joined_linearly():
    t = np.arange(61)
    zigzag = np.abs(((t / 10.0) % 2) - 1.0) * 0.5          # straight lines with corners at the keys
    feats = _motion(zigzag)
    errs = held_out_errors(_net(), NORM, feats, KEYS)
    assert errs["linear"] < errs["hermite"]
    out, chosen = most_likely(_net(), NORM, feats[None], KEYS)
    assert chosen == ["linear"]
    np.testing.assert_allclose(out[0, :, 0, 0], zigzag, atol=1e-5)     # exact, corners and all


def test_the_inbetweener_joins_the_keys_only_where_it_clearly_wins():
    smooth = 0.4 * np.sin(np.arange(61) / 9.0)
    feats = _motion(smooth)
    _, chosen = most_likely(_net(), NORM, feats[None], KEYS)
    assert chosen == ["hermite"]                 # an untrained in-betweener is the Hermite curve: no clear win
    _, chosen = most_likely(_net(bias=0.5), NORM, feats[None], KEYS)
    assert chosen == ["hermite"]                 # a residual that misses the left-out keys is not trusted
    errs = {"in-betweener": 0.01, "hermite": 0.02, "linear": 0.03}
    from core.inbetweening import MARGIN, _choice
    assert _choice(errs) == "in-betweener"
    assert _choice(errs | {"in-betweener": 0.02 * MARGIN * 1.01}) == "hermite"     # within the margin: the curve


def test_two_keys_leave_nothing_to_hold_out():
    keys = np.zeros(20, dtype=bool)
    keys[[0, 19]] = True
    feats = _motion(np.linspace(0, 1, 20))
    assert held_out_errors(_net(), NORM, feats, keys) is None
    _, chosen = most_likely(_net(), NORM, feats[None], keys)
    assert chosen == ["in-betweener"]
