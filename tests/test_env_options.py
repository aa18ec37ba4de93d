"""Options, actions and seeds as an outside RL user passes them (review of the envs).

Oracle: each bad value below used to be accepted at construction and then hung the
route draw, crashed mid-episode with an error not naming the option, gave NaN rewards
or observations outside the space, or was silently clipped or ignored; the manual
(``RideHeightEnv``'s docstring) says invalid arguments raise an error naming them.
"""

import os
import signal
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

from truckroad_sim.env.ride_height import EnvConfig, RideHeightEnv
from truckroad_sim.env.vector import RideHeightVectorEnv

SHORT = {"route_length": 300.0}


def _headless_child(code: str, *unset: str, timeout: float = 120.0) -> str:
    """stdout of ``python -c code`` run without a display and without the variables
    ``unset`` (so the child picks its GL backend or llvmpipe threads as a user's script
    would); skips without OpenGL, fails on a non-zero exit or a hang. The child runs in
    its own process group, so a hang takes any workers it forked down with it."""
    from truckroad_sim.sim.render import gl_available

    if not gl_available():
        pytest.skip("no OpenGL")
    drop = {*unset, "DISPLAY", "WAYLAND_DISPLAY"}
    env = {k: v for k, v in os.environ.items() if k not in drop}
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, env=env, start_new_session=True,
    )  # fmt: skip
    try:
        stdout, stderr = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"the child hung for {timeout:g} s:\n{code}")
    assert proc.returncode == 0, stderr[-800:]
    return stdout


BAD_OPTIONS = [
    # (kwargs, the option and value the message must name)
    ({"segment_length": (0.0, 0.0)}, r"segment_length \(0.0, 0.0\)"),  # hung the draw
    ({"segment_length": (1200.0, 300.0)}, r"segment_length \(1200.0, 300.0\)"),
    ({"segment_length": (300.0,)}, r"segment_length \(300.0,\)"),
    ({"speed_wobble": -1.0}, "speed_wobble -1.0"),
    ({"class_probs": {"Z": 1.0}}, "class_probs: unknown class 'Z'"),
    ({"class_probs": {"A": 0.0}}, r"class_probs \{'A': 0.0\}"),
    ({"class_speeds": {"A": (60.0, 80.0)}}, r"class_speeds: no speed range .*'B'"),
    ({"class_speeds": {"A": (90.0, 80.0)}}, r"class_speeds\['A'\] = \(90.0, 80.0\)"),
    ({"levels": ()}, r"levels \(\)"),
    ({"levels": "normal"}, "levels 'normal': give a list"),
    ({"levels": (-40, 0, 40)}, "levels: -40 is outside the ECU's limits"),  # mm for m
    ({"levels": ("500 mm",)}, "levels: '500 mm' is outside"),
    ({"levels": (float("nan"),)}, "levels: nan"),
    ({"levels": ("normal", 0.0)}, "levels: 0.0 and 'normal' are the same level"),
    ({"payloads": ()}, r"payloads \(\)"),
    ({"payloads": "unladen"}, "payloads 'unladen': give a list"),
    ({"weights": [1, 2]}, r"weights \[1, 2\]: give a dict"),
    ({"weights": {"aero": True}}, r"weights\['aero'\] = True"),
    ({"route_length": "500"}, "route_length '500'"),
    ({"max_episode_steps": 2.5}, "max_episode_steps 2.5"),
    ({"max_episode_steps": "5"}, "max_episode_steps '5'"),
    ({"decision_period": True}, "decision_period True"),
    ({"short_window": 0.0}, "short_window 0.0"),
    ({"long_window": float("nan")}, "long_window nan"),
    ({"drag_per_10mm": float("nan")}, "drag_per_10mm nan"),  # NaN rewards
    ({"air_density": -1.0}, "air_density -1.0"),
    ({"reward_scale": -1.0}, "reward_scale -1.0"),  # would invert the reward
    ({"reward_scale": "1"}, "reward_scale '1'"),
    ({"reservoir_pressure": float("nan")}, "reservoir_pressure nan"),
    ({"ramp_tolerance": float("nan")}, "ramp_tolerance nan"),
    ({"dock_horizon": "yes"}, "dock_horizon 'yes'"),
    ({"width": 0}, "width 0 px"),
    ({"height": 10.5}, "height 10.5 px"),
    ({"version": "v1", "preview_range": 30.0, "preview_points": 2.5}, "preview_points 2.5"),
    (
        {"version": "v1", "preview_range": 30.0, "preview_points": 20, "preview_noise": np.nan},
        "preview_noise nan",
    ),
    ({"version": "v1", "preview_range": np.inf, "preview_points": 20}, "preview_range inf"),
    # v1 draws its own class and speed segments: these were silently ignored
    ({"version": "v1", "class_probs": {"E": 1.0}}, "RideHeight-v1 class_probs"),
    ({"version": "v1", "speed_wobble": 0.1}, "RideHeight-v1 speed_wobble 0.1"),
]  # fmt: skip


@pytest.mark.parametrize(("kw", "message"), BAD_OPTIONS, ids=[m for _, m in BAD_OPTIONS])
def test_bad_option_is_a_value_error_at_construction(kw, message):
    with pytest.raises(ValueError, match=message):
        EnvConfig.from_kwargs(**kw)


def test_numpy_scalars_and_json_lists_are_accepted():
    # as a sweep script or a JSON config gives them
    cfg = EnvConfig.from_kwargs(
        version="v1",
        decision_period=np.int64(1),
        max_episode_steps=np.int64(5),
        weights={"aero": np.float32(0.2)},
        levels=["-40 mm", "NL2", "normal", "NL3"],
        segment_length=[300.0, 1200.0],  # the default, as JSON has it
    )
    assert cfg.decision_period == 1.0 and cfg.weights["aero"] == pytest.approx(0.2)
    assert cfg.levels == ("-40 mm", "NL2", "normal", "NL3")


def test_short_window_longer_than_the_long_one_averages_its_own_window():
    # the buffer held only the long window: a 12 s "short" mean summed 10 s of samples
    # and divided by 12 s of them (0.83 of the true mean, no error)
    env = RideHeightEnv(short_window=12.0, long_window=10.0, **SHORT)
    obs, _ = env.reset(seed=0, options={"route": "smooth"})
    names = env.feature_names
    # at the static start every sample is the same: every mean equals the last sample
    for s in ("level", "pressure_left"):
        last = obs[names.index(f"{s}_last")]
        assert obs[names.index(f"{s}_mean_short")] == pytest.approx(last, rel=1e-6)


@pytest.mark.parametrize(
    ("kw", "bad"),
    [
        ({}, [-1, 5, 1.5, "1", None, np.array([1, 2])]),  # Discrete(4): -1 wrapped to NL3
        ({"action_type": "relative"}, [-1, 3]),
        ({"action_type": "continuous"}, [np.array([np.nan]), np.array([0.1, 0.2]), "0.3"]),
    ],
)
def test_actions_outside_the_space_are_value_errors(kw, bad):
    env = RideHeightEnv(**SHORT, **kw)
    env.reset(seed=0)
    for a in bad:
        with pytest.raises(ValueError, match="RideHeight action"):
            env.step(a)
    # accepted forms: python and numpy ints, 0-d and (1,) arrays; the box clips
    if env.action_space.shape == ():
        for a in (0, np.int64(1), np.int32(1), np.array(1), np.array([1]), np.uint8(2)):
            env.step(a)
        if not kw:  # discrete: index 0 is the lowest level
            info = env.step(np.int64(0))[4]
            assert info["level_command"] == pytest.approx(env.level_values[0])
    else:
        _, _, _, _, info = env.step(np.array([5.0], np.float32))
        assert info["level_command"] == pytest.approx(env.level_span[1])
        _, _, _, _, info = env.step(np.float64(-1.0))
        assert info["level_command"] == pytest.approx(env.level_span[0])


def test_vector_env_checks_actions_seeds_and_reset():
    venv = RideHeightVectorEnv(3, nthread=1, **SHORT)
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        venv.step(np.zeros(3, dtype=np.int64))
    o1, _ = venv.reset(seed=np.int64(7))  # a numpy seed as a python one
    o2, _ = RideHeightVectorEnv(3, nthread=1, **SHORT).reset(seed=[7, 8, 9])
    assert o1.tobytes() == o2.tobytes()
    for a in (np.array([0, 1]), np.array([0, 1, 2, 3]), np.array([-1, 0, 0]), np.array([0, 1, 7])):
        with pytest.raises(ValueError, match="RideHeight action"):
            venv.step(a)
    venv.step(np.array([[0], [1], [2]]))  # (n, 1) is n actions


def test_rgb_array_larger_than_the_mjcf_offscreen_buffer():
    from truckroad_sim.sim.render import gl_available

    if not gl_available():
        pytest.skip("no OpenGL")
    env = RideHeightEnv(render_mode="rgb_array", width=800, height=500, **SHORT)
    env.reset(seed=0)
    frame = env.render()  # was: "Image width 800 > framebuffer width 640"
    assert frame.shape == (500, 800, 3) and frame.dtype == np.uint8
    assert frame.std() > 0  # a picture, not a blank buffer
    env.close()
    env.close()


def test_vector_module_imported_first_still_renders_headless():
    # MUJOCO_GL=egl was set by ride_height only: importing env.vector (or env.sb3) first
    # imported mujoco through core with no GL backend ("no OpenGL context")
    code = (
        "import os\n"
        "from truckroad_sim.env.vector import RideHeightVectorEnv\n"
        "v = RideHeightVectorEnv(1, render_mode='rgb_array', route_length=300.0)\n"
        "v.reset(seed=0)\n"
        "print(v.render()[0].shape, os.environ.get('MUJOCO_GL'))\n"
    )
    assert "(320, 480, 3) egl" in _headless_child(code, "MUJOCO_GL")


def test_env_renders_headless_when_mujoco_was_imported_first():
    # mujoco.Renderer takes its GL backend from the moment mujoco is first imported: a
    # process that imported mujoco before the env (a test run, a notebook, a user's
    # script) had none headless; the env's renderer now makes its own context
    code = (
        "import mujoco\n"
        "from truckroad_sim.env import RideHeightEnv\n"
        "e = RideHeightEnv(render_mode='rgb_array', route_length=300.0)\n"
        "e.reset(seed=0)\n"
        "f = e.render()\n"
        "print(f.shape, int(f.max()))\n"
    )
    shape, top = _headless_child(code, "MUJOCO_GL").split(")")
    assert shape == "(320, 480, 3" and int(top) > 0  # a drawn frame, not a black one


def test_make_vec_async_with_kwargs_equals_the_batch_env():
    kw = {"version": "v1", "route_length": 100.0, "max_episode_steps": 3}
    a = gym.make_vec("TruckRoad/RideHeight-v1", 2, vectorization_mode="async", **kw)
    b = gym.make_vec("TruckRoad/RideHeight-v1", 2, vectorization_mode="vector_entry_point", **kw)
    try:
        oa, _ = a.reset(seed=3)
        ob, _ = b.reset(seed=3)
        assert oa.tobytes() == ob.tobytes()
        for _ in range(5):  # through one NEXT_STEP autoreset
            act = np.array([0, 4])
            ra, rb = a.step(act), b.step(act)
            for x, y in zip(ra[:4], rb[:4], strict=True):
                assert np.array_equal(x, y)
    finally:
        a.close()
        b.close()


def test_route_length_with_the_frozen_training_set_is_an_error():
    """It was ignored silently: the frozen training routes have their own 2 km."""
    with pytest.raises(ValueError, match=r"route_length 500.0 with route_set='train'"):
        RideHeightEnv(version="v1", route_set="train", route_length=500.0)
    RideHeightEnv(version="v1", route_set="train")  # without it: fine


def test_async_vector_env_renders_after_the_parent_rendered():
    # llvmpipe's worker threads do not survive fork: a forked AsyncVectorEnv worker
    # rendering after its parent had rendered hung for ever (gl_context now asks
    # llvmpipe to rasterise in the calling thread unless the user set LP_NUM_THREADS)
    code = (
        "import gymnasium as gym\n"
        "import truckroad_sim.env\n"
        "kw = dict(render_mode='rgb_array', route_length=300.0)\n"
        "e = gym.make('TruckRoad/RideHeight-v1', **kw)\n"
        "e.reset(seed=0)\n"
        "e.render()\n"
        "v = gym.make_vec('TruckRoad/RideHeight-v1', 2, vectorization_mode='async', **kw)\n"
        "v.reset(seed=0)\n"
        "frames = v.render()\n"
        "print([f.shape for f in frames], min(int(f.max()) for f in frames))\n"
        "v.close()\n"
    )
    stdout = _headless_child(code, "LP_NUM_THREADS", timeout=90.0)
    shapes, top = stdout.rsplit("]", 1)
    assert shapes == "[(320, 480, 3), (320, 480, 3)" and int(top) > 0
