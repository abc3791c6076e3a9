"""Numbers printed in the paper's Appendix C (Tables 9-13), transcribed from motif-paper.tex.

``APPENDIX[method][K]`` holds, for one block of a table: ``rates`` — the per-pair success
rates (%) per robot in the column order PushCube, PlaceSphere, PullCube, LiftPegUpright,
PickCube, StackCube — and the aggregates the paper prints for that block: per-robot
``global``/``transfer`` and ``cross_emb_global``/``cross_emb_transfer``. The Few cells
(yellow in the paper) follow Table 2a. ``MAIN_TABLE`` is Table 1 (Transfer, Global).
``paper_pairs`` turns a block into PairResults out of 50 rollouts (every printed rate is a
multiple of 2%, so the counts are exact; success_at_end is set to half, for the tests).
"""

from motif_rl.eval.metrics import PairResult
from motif_rl.eval.protocol import PAPER_ALLOCATION, parse_pair_key

TASKS = ("PushCube", "PlaceSphere", "PullCube", "LiftPegUpright", "PickCube", "StackCube")

APPENDIX = {
    # Table 9
    "diffusion_policy": {
        1: {
            "rates": {
                "panda": (56.0, 6.0, 86.0, 16.0, 0.0, 0.0),
                "xarm6": (92.0, 2.0, 28.0, 0.0, 12.0, 8.0),
                "widowxai": (80.0, 2.0, 38.0, 56.0, 4.0, 0.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 27.33, "xarm6": 23.67, "widowxai": 30.0},
            "transfer": {"panda": 31.0, "xarm6": 14.0, "widowxai": 2.0},
            "cross_emb_global": 27.0,
            "cross_emb_transfer": 15.67,
        },
        3: {
            "rates": {
                "panda": (38.0, 0.0, 92.0, 44.0, 20.0, 4.0),
                "xarm6": (84.0, 2.0, 44.0, 0.0, 2.0, 0.0),
                "widowxai": (74.0, 4.0, 6.0, 70.0, 80.0, 0.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 33.0, "xarm6": 22.0, "widowxai": 39.0},
            "transfer": {"panda": 19.0, "xarm6": 22.0, "widowxai": 40.0},
            "cross_emb_global": 31.33,
            "cross_emb_transfer": 27.0,
        },
        5: {
            "rates": {
                "panda": (34.0, 8.0, 76.0, 36.0, 20.0, 0.0),
                "xarm6": (78.0, 2.0, 72.0, 0.0, 4.0, 0.0),
                "widowxai": (62.0, 6.0, 20.0, 68.0, 60.0, 2.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 29.0, "xarm6": 26.0, "widowxai": 36.33},
            "transfer": {"panda": 21.0, "xarm6": 36.0, "widowxai": 31.0},
            "cross_emb_global": 30.44,
            "cross_emb_transfer": 29.33,
        },
        10: {
            "rates": {
                "panda": (86.0, 2.0, 84.0, 40.0, 14.0, 0.0),
                "xarm6": (86.0, 14.0, 72.0, 4.0, 0.0, 12.0),
                "widowxai": (78.0, 0.0, 28.0, 66.0, 60.0, 4.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 37.67, "xarm6": 31.33, "widowxai": 39.33},
            "transfer": {"panda": 44.0, "xarm6": 38.0, "widowxai": 32.0},
            "cross_emb_global": 36.11,
            "cross_emb_transfer": 38.0,
        },
        50: {
            "rates": {
                "panda": (94.0, 6.0, 82.0, 34.0, 16.0, 0.0),
                "xarm6": (84.0, 0.0, 94.0, 0.0, 8.0, 2.0),
                "widowxai": (56.0, 10.0, 40.0, 76.0, 80.0, 2.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 38.67, "xarm6": 31.33, "widowxai": 44.0},
            "transfer": {"panda": 50.0, "xarm6": 47.0, "widowxai": 41.0},
            "cross_emb_global": 38.0,
            "cross_emb_transfer": 46.0,
        },
    },
    # Table 10
    "hpt": {
        1: {
            "rates": {
                "panda": (16.0, 0.0, 52.0, 0.0, 48.0, 0.0),
                "xarm6": (44.0, 18.0, 0.0, 4.0, 64.0, 0.0),
                "widowxai": (12.0, 14.0, 68.0, 0.0, 40.0, 0.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 19.33, "xarm6": 21.67, "widowxai": 22.33},
            "transfer": {"panda": 8.0, "xarm6": 2.0, "widowxai": 20.0},
            "cross_emb_global": 21.11,
            "cross_emb_transfer": 10.0,
        },
        3: {
            "rates": {
                "panda": (22.0, 4.0, 58.0, 4.0, 70.0, 0.0),
                "xarm6": (18.0, 26.0, 0.0, 2.0, 76.0, 8.0),
                "widowxai": (6.0, 24.0, 42.0, 0.0, 62.0, 0.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 26.33, "xarm6": 21.67, "widowxai": 22.33},
            "transfer": {"panda": 13.0, "xarm6": 1.0, "widowxai": 31.0},
            "cross_emb_global": 23.44,
            "cross_emb_transfer": 15.0,
        },
        5: {
            "rates": {
                "panda": (30.0, 4.0, 64.0, 10.0, 76.0, 2.0),
                "xarm6": (30.0, 24.0, 6.0, 2.0, 70.0, 2.0),
                "widowxai": (26.0, 20.0, 42.0, 4.0, 60.0, 2.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 31.0, "xarm6": 22.33, "widowxai": 25.67},
            "transfer": {"panda": 17.0, "xarm6": 4.0, "widowxai": 31.0},
            "cross_emb_global": 26.33,
            "cross_emb_transfer": 17.33,
        },
        10: {
            "rates": {
                "panda": (36.0, 6.0, 70.0, 2.0, 70.0, 2.0),
                "xarm6": (38.0, 28.0, 22.0, 12.0, 72.0, 2.0),
                "widowxai": (26.0, 14.0, 52.0, 0.0, 80.0, 2.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 31.0, "xarm6": 29.0, "widowxai": 29.0},
            "transfer": {"panda": 21.0, "xarm6": 17.0, "widowxai": 41.0},
            "cross_emb_global": 29.67,
            "cross_emb_transfer": 26.33,
        },
        50: {
            "rates": {
                "panda": (70.0, 22.0, 54.0, 8.0, 56.0, 2.0),
                "xarm6": (40.0, 28.0, 68.0, 12.0, 48.0, 0.0),
                "widowxai": (28.0, 12.0, 44.0, 46.0, 94.0, 0.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 35.33, "xarm6": 32.67, "widowxai": 37.33},
            "transfer": {"panda": 46.0, "xarm6": 40.0, "widowxai": 47.0},
            "cross_emb_global": 35.11,
            "cross_emb_transfer": 44.33,
        },
    },
    # Table 11
    "gr00t_n1": {
        1: {
            "rates": {
                "panda": (44.0, 0.0, 56.0, 30.0, 84.0, 22.0),
                "xarm6": (76.0, 48.0, 24.0, 8.0, 98.0, 26.0),
                "widowxai": (72.0, 30.0, 52.0, 62.0, 54.0, 0.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 39.33, "xarm6": 46.67, "widowxai": 45.0},
            "transfer": {"panda": 22.0, "xarm6": 16.0, "widowxai": 27.0},
            "cross_emb_global": 43.67,
            "cross_emb_transfer": 21.67,
        },
        3: {
            "rates": {
                "panda": (50.0, 10.0, 54.0, 52.0, 84.0, 22.0),
                "xarm6": (78.0, 60.0, 32.0, 28.0, 100.0, 26.0),
                "widowxai": (74.0, 30.0, 66.0, 68.0, 78.0, 0.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 45.33, "xarm6": 54.0, "widowxai": 52.67},
            "transfer": {"panda": 30.0, "xarm6": 30.0, "widowxai": 39.0},
            "cross_emb_global": 50.67,
            "cross_emb_transfer": 33.0,
        },
        5: {
            "rates": {
                "panda": (52.0, 4.0, 60.0, 42.0, 84.0, 22.0),
                "xarm6": (78.0, 56.0, 34.0, 28.0, 100.0, 28.0),
                "widowxai": (76.0, 20.0, 72.0, 60.0, 90.0, 2.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 44.0, "xarm6": 54.0, "widowxai": 53.33},
            "transfer": {"panda": 28.0, "xarm6": 31.0, "widowxai": 46.0},
            "cross_emb_global": 50.44,
            "cross_emb_transfer": 35.0,
        },
        10: {
            "rates": {
                "panda": (88.0, 16.0, 58.0, 32.0, 82.0, 24.0),
                "xarm6": (80.0, 56.0, 52.0, 26.0, 100.0, 18.0),
                "widowxai": (68.0, 10.0, 56.0, 62.0, 82.0, 4.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 50.0, "xarm6": 55.33, "widowxai": 47.0},
            "transfer": {"panda": 52.0, "xarm6": 39.0, "widowxai": 43.0},
            "cross_emb_global": 50.78,
            "cross_emb_transfer": 44.67,
        },
        50: {
            "rates": {
                "panda": (100.0, 32.0, 52.0, 40.0, 82.0, 26.0),
                "xarm6": (90.0, 58.0, 98.0, 8.0, 100.0, 12.0),
                "widowxai": (66.0, 32.0, 64.0, 66.0, 96.0, 12.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 55.33, "xarm6": 61.0, "widowxai": 56.0},
            "transfer": {"panda": 66.0, "xarm6": 53.0, "widowxai": 54.0},
            "cross_emb_global": 57.44,
            "cross_emb_transfer": 57.67,
        },
    },
    # Table 12
    "pi0": {
        1: {
            "rates": {
                "panda": (66.0, 30.0, 88.0, 20.0, 84.0, 34.0),
                "xarm6": (84.0, 44.0, 32.0, 0.0, 94.0, 28.0),
                "widowxai": (48.0, 24.0, 40.0, 36.0, 68.0, 4.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 53.67, "xarm6": 47.0, "widowxai": 36.67},
            "transfer": {"panda": 48.0, "xarm6": 16.0, "widowxai": 36.0},
            "cross_emb_global": 45.78,
            "cross_emb_transfer": 33.33,
        },
        3: {
            "rates": {
                "panda": (48.0, 46.0, 80.0, 16.0, 80.0, 32.0),
                "xarm6": (78.0, 54.0, 46.0, 10.0, 86.0, 34.0),
                "widowxai": (36.0, 38.0, 42.0, 62.0, 78.0, 2.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 50.33, "xarm6": 51.33, "widowxai": 43.0},
            "transfer": {"panda": 47.0, "xarm6": 28.0, "widowxai": 40.0},
            "cross_emb_global": 48.22,
            "cross_emb_transfer": 38.33,
        },
        5: {
            "rates": {
                "panda": (74.0, 56.0, 76.0, 18.0, 78.0, 34.0),
                "xarm6": (80.0, 66.0, 66.0, 10.0, 80.0, 28.0),
                "widowxai": (62.0, 24.0, 58.0, 70.0, 68.0, 0.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 56.0, "xarm6": 55.0, "widowxai": 47.0},
            "transfer": {"panda": 65.0, "xarm6": 38.0, "widowxai": 34.0},
            "cross_emb_global": 52.67,
            "cross_emb_transfer": 45.67,
        },
        10: {
            "rates": {
                "panda": (70.0, 42.0, 78.0, 50.0, 86.0, 42.0),
                "xarm6": (80.0, 68.0, 84.0, 52.0, 84.0, 32.0),
                "widowxai": (62.0, 32.0, 50.0, 70.0, 88.0, 2.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 61.33, "xarm6": 66.67, "widowxai": 50.67},
            "transfer": {"panda": 56.0, "xarm6": 68.0, "widowxai": 45.0},
            "cross_emb_global": 59.56,
            "cross_emb_transfer": 56.33,
        },
        50: {
            "rates": {
                "panda": (90.0, 82.0, 80.0, 48.0, 90.0, 48.0),
                "xarm6": (76.0, 66.0, 78.0, 34.0, 84.0, 42.0),
                "widowxai": (50.0, 48.0, 40.0, 54.0, 98.0, 24.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 73.0, "xarm6": 63.33, "widowxai": 52.33},
            "transfer": {"panda": 86.0, "xarm6": 56.0, "widowxai": 61.0},
            "cross_emb_global": 62.89,
            "cross_emb_transfer": 67.67,
        },
    },
    # Table 13
    "motif": {
        1: {
            "rates": {
                "panda": (98.0, 14.0, 94.0, 18.0, 96.0, 60.0),
                "xarm6": (80.0, 90.0, 70.0, 2.0, 100.0, 66.0),
                "widowxai": (56.0, 38.0, 50.0, 40.0, 30.0, 2.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 63.33, "xarm6": 68.0, "widowxai": 36.0},
            "transfer": {"panda": 56.0, "xarm6": 36.0, "widowxai": 16.0},
            "cross_emb_global": 55.78,
            "cross_emb_transfer": 36.0,
        },
        3: {
            "rates": {
                "panda": (94.0, 26.0, 96.0, 28.0, 72.0, 42.0),
                "xarm6": (86.0, 90.0, 54.0, 16.0, 100.0, 76.0),
                "widowxai": (34.0, 42.0, 18.0, 22.0, 98.0, 2.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 59.67, "xarm6": 70.33, "widowxai": 36.0},
            "transfer": {"panda": 60.0, "xarm6": 35.0, "widowxai": 50.0},
            "cross_emb_global": 55.33,
            "cross_emb_transfer": 48.33,
        },
        5: {
            "rates": {
                "panda": (96.0, 44.0, 90.0, 28.0, 84.0, 70.0),
                "xarm6": (84.0, 88.0, 68.0, 24.0, 94.0, 64.0),
                "widowxai": (60.0, 46.0, 32.0, 22.0, 88.0, 6.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 68.67, "xarm6": 70.33, "widowxai": 42.33},
            "transfer": {"panda": 70.0, "xarm6": 46.0, "widowxai": 47.0},
            "cross_emb_global": 60.44,
            "cross_emb_transfer": 54.33,
        },
        10: {
            "rates": {
                "panda": (98.0, 50.0, 98.0, 28.0, 90.0, 52.0),
                "xarm6": (84.0, 80.0, 72.0, 42.0, 94.0, 54.0),
                "widowxai": (64.0, 30.0, 8.0, 44.0, 90.0, 10.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 69.33, "xarm6": 71.0, "widowxai": 41.0},
            "transfer": {"panda": 74.0, "xarm6": 57.0, "widowxai": 50.0},
            "cross_emb_global": 60.44,
            "cross_emb_transfer": 60.33,
        },
        50: {
            "rates": {
                "panda": (100.0, 72.0, 94.0, 48.0, 96.0, 56.0),
                "xarm6": (76.0, 94.0, 96.0, 42.0, 94.0, 72.0),
                "widowxai": (72.0, 2.0, 60.0, 6.0, 100.0, 22.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 77.33, "xarm6": 79.0, "widowxai": 43.67},
            "transfer": {"panda": 85.0, "xarm6": 69.0, "widowxai": 61.0},
            "cross_emb_global": 66.67,
            "cross_emb_transfer": 71.67,
        },
    },
    # Table 13
    "motif_only_stage3": {
        1: {
            "rates": {
                "panda": (80.0, 8.0, 96.0, 16.0, 88.0, 52.0),
                "xarm6": (72.0, 92.0, 34.0, 6.0, 98.0, 54.0),
                "widowxai": (74.0, 50.0, 46.0, 6.0, 54.0, 2.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 56.67, "xarm6": 59.33, "widowxai": 38.67},
            "transfer": {"panda": 44.0, "xarm6": 20.0, "widowxai": 28.0},
            "cross_emb_global": 51.56,
            "cross_emb_transfer": 30.67,
        },
        3: {
            "rates": {
                "panda": (68.0, 28.0, 74.0, 34.0, 76.0, 48.0),
                "xarm6": (66.0, 98.0, 76.0, 14.0, 96.0, 54.0),
                "widowxai": (68.0, 60.0, 56.0, 42.0, 76.0, 0.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 54.67, "xarm6": 67.33, "widowxai": 50.33},
            "transfer": {"panda": 48.0, "xarm6": 45.0, "widowxai": 38.0},
            "cross_emb_global": 57.44,
            "cross_emb_transfer": 43.67,
        },
        5: {
            "rates": {
                "panda": (84.0, 28.0, 94.0, 10.0, 88.0, 46.0),
                "xarm6": (74.0, 94.0, 56.0, 26.0, 90.0, 68.0),
                "widowxai": (52.0, 44.0, 30.0, 4.0, 86.0, 4.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 58.33, "xarm6": 68.0, "widowxai": 36.67},
            "transfer": {"panda": 56.0, "xarm6": 41.0, "widowxai": 45.0},
            "cross_emb_global": 54.33,
            "cross_emb_transfer": 47.33,
        },
        10: {
            "rates": {
                "panda": (92.0, 40.0, 72.0, 18.0, 86.0, 54.0),
                "xarm6": (78.0, 92.0, 70.0, 50.0, 98.0, 62.0),
                "widowxai": (68.0, 34.0, 60.0, 30.0, 94.0, 2.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 60.33, "xarm6": 75.0, "widowxai": 48.0},
            "transfer": {"panda": 66.0, "xarm6": 60.0, "widowxai": 48.0},
            "cross_emb_global": 61.11,
            "cross_emb_transfer": 58.0,
        },
        50: {
            "rates": {
                "panda": (98.0, 72.0, 94.0, 48.0, 96.0, 56.0),
                "xarm6": (76.0, 94.0, 96.0, 42.0, 94.0, 72.0),
                "widowxai": (72.0, 2.0, 60.0, 6.0, 100.0, 22.0),
            },
            "few": {"panda": (0, 1), "xarm6": (2, 3), "widowxai": (4, 5)},
            "global": {"panda": 77.33, "xarm6": 79.0, "widowxai": 43.67},
            "transfer": {"panda": 85.0, "xarm6": 69.0, "widowxai": 61.0},
            "cross_emb_global": 66.67,
            "cross_emb_transfer": 71.67,
        },
    },
}

# Table 1 (main results): {method: {K: (Transfer, Global)}}
MAIN_TABLE = {
    "diffusion_policy": {
        1: (15.67, 27.00),
        3: (27.00, 31.33),
        5: (29.33, 30.44),
        10: (38.00, 36.11),
        50: (46.00, 38.00),
    },
    "hpt": {
        1: (10.00, 21.11),
        3: (15.00, 23.44),
        5: (17.33, 26.33),
        10: (26.33, 29.67),
        50: (44.33, 35.11),
    },
    "pi0": {
        1: (33.33, 45.78),
        3: (38.33, 48.22),
        5: (45.67, 52.67),
        10: (56.33, 59.56),
        50: (67.67, 62.89),
    },
    "gr00t_n1": {
        1: (21.67, 43.67),
        3: (33.00, 50.67),
        5: (35.00, 50.44),
        10: (44.67, 50.78),
        50: (57.67, 57.44),
    },
    "motif": {
        1: (36.00, 55.78),
        3: (48.33, 55.33),
        5: (54.33, 60.44),
        10: (60.33, 60.44),
        50: (75.00, 66.00),
    },
}

# Table 3 (ablation): Transfer of "w/o Motif Guidance" per K.
NO_MOTIF_TRANSFER = {1: 30.67, 3: 43.67, 5: 47.33, 10: 58.00, 50: 71.67}

ROBOTS = ("panda", "xarm6", "widowxai")


def block_rates(method: str, shots: int) -> dict[str, float]:
    """``{"robot/Task": rate}`` of one Appendix C block."""
    rates = APPENDIX[method][shots]["rates"]
    return {f"{r}/{t}": v for r in ROBOTS for t, v in zip(TASKS, rates[r])}


def paper_pairs(method="motif", shots=5, episodes=50):
    """PairResults with the paper's per-pair rates as counts out of 50 rollouts."""
    out = []
    for key, rate in block_rates(method, shots).items():
        robot, task = parse_pair_key(key)
        k = rate * episodes / 100
        assert k == int(k)
        out.append(
            PairResult(
                robot,
                task,
                PAPER_ALLOCATION[robot][task] == "few",
                episodes,
                int(k),
                int(k) // 2,
                40.0,
                1.5,
            )
        )
    return out
