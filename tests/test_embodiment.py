"""sim_bullet's bodies satisfy the protocol mirror_analysis drives, and share its vocabulary."""

from __future__ import annotations

import numpy as np

import mirror_analysis.model.encoding as enc
import sim_bullet
from mirror_analysis import MirrorNetwork, NetworkConfig, TrainingConfig
from mirror_analysis.embodiment import Embodiment, StateLike
from mirror_analysis.model.config import HMConfig, SOMConfig
from mirror_analysis.synthetic import toy_demonstrations


def test_both_bodies_satisfy_the_embodiment_protocol():
    with sim_bullet.KinematicTwin("go") as twin, sim_bullet.BulletEmbodiment("go") as body:
        for b in (twin, body):
            assert isinstance(b, Embodiment)
            assert isinstance(b.state, StateLike)


def test_the_packages_share_one_vocabulary():
    assert enc.ACTIONS == sim_bullet.ACTIONS
    assert enc.WORDS == sim_bullet.BEHAVIOURS


def test_a_network_drives_the_kinematic_twin_in_closed_loop():
    net = MirrorNetwork(
        NetworkConfig(
            hm=HMConfig(n_rows=8, n_cols=8),
            som=SOMConfig(n_rows=6, n_cols=6),
            training=TrainingConfig(hm_samples=2000, som_samples=2000),
        )
    ).fit(toy_demonstrations(2000, np.random.default_rng(0)), progress=False)
    twin = sim_bullet.KinematicTwin("go")
    twin.reset(sim_bullet.State(30.0, 0.0, 0.0))
    for _ in range(5):
        action = net.act(*twin.vision_frame(), "go")
        assert action in enc.ACTIONS
        twin.apply(action)
    assert twin.state != sim_bullet.State(30.0, 0.0, 0.0)
