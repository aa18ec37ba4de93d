"""The Gymnasium ride-height environments (issues 7 and 10)."""

import json
import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

from truckroad_sim.env.baselines import batch_info, make_baseline
from truckroad_sim.env.core import truck_model
from truckroad_sim.env.evaluate import run_policy
from truckroad_sim.env.registration import ENV_ID, ENV_IDS, register_envs
from truckroad_sim.env.ride_height import RideHeightEnv
from truckroad_sim.env.vector import RideHeightVectorEnv
from truckroad_sim.sim.render import gl_available

SHORT = {"route_length": 400.0}


def _rollout(env, actions, seed):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for a in actions:
        obs, r, term, trunc, _info = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


def test_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    env = RideHeightEnv(**SHORT)
    check_env(env, skip_render_check=True)


V1_SHORT = {"version": "v1", "route_length": 300.0}
V1_VARIANTS = [
    {"action_type": "discrete"},
    {"action_type": "continuous"},
    {"action_type": "discrete", "preview_range": 30.0, "preview_points": 20},
    {"action_type": "continuous", "preview_range": 30.0, "preview_points": 20},
]


@pytest.mark.parametrize("variant", V1_VARIANTS, ids=["v1-d", "v1-c", "preview-d", "preview-c"])
def test_v1_variants_pass_check_env(variant):
    from gymnasium.utils.env_checker import check_env

    env = RideHeightEnv(**V1_SHORT, **variant)
    check_env(env, skip_render_check=True)
    assert np.isfinite(env.observation_space.low).all()
    assert len(env.feature_names) == env.observation_space.shape[0]


def test_registered_ids_make_with_max_episode_steps():
    register_envs()
    for env_id in ENV_IDS:
        env = gym.make(env_id, max_episode_steps=5, route_length=300.0)
        env.reset(seed=0)
        n = 0
        while True:
            *_, term, trunc, _ = env.step(env.action_space.sample())
            n += 1
            if term or trunc:
                break
        assert n == 5
        venv = gym.make_vec(
            env_id,
            num_envs=2,
            vectorization_mode="vector_entry_point",
            max_episode_steps=4,
            route_length=300.0,
        )
        venv.reset(seed=0)
        for _ in range(3):
            *_, term, trunc, _ = venv.step(venv.action_space.sample())
            assert not trunc.any()
        *_, term, trunc, _ = venv.step(venv.action_space.sample())
        assert trunc.all()
    assert gym.make("TruckRoad/RideHeightPreview-v1").unwrapped.config.preview_points == 20


def test_v1_reward_is_the_sum_of_its_info_terms_and_costs_have_units():
    from truckroad_sim.env.ride_height import COST_UNITS, DEFAULT_WEIGHTS_V1

    env = RideHeightEnv(**V1_SHORT, preview_range=30.0, preview_points=20)
    env.reset(seed=4)
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(400):
        _, r, _, trunc, info = env.step(int(rng.integers(0, 4)))
        terms = [info[f"reward_{k}"] for k in COST_UNITS]
        assert r == sum(terms)  # the same additions in the same order
        for key, (cost_key, _unit, _src, _scale) in COST_UNITS.items():
            # weighted term = -scale * weight * cost, the cost in its unit
            expect = -100.0 * DEFAULT_WEIGHTS_V1[key] * info[cost_key]
            assert info[f"reward_{key}"] == pytest.approx(expect, rel=1e-12, abs=1e-15)
            if info[cost_key] != 0:
                seen.add(key)
        if trunc:
            break
    # the costs that any 300 m drive with random levels incurs
    assert {"aero", "comfort", "level_change"} <= seen
    # the compressor term prices free air isentropically (gamma 1.4) to 13.5 bar absolute
    # at 20 C with an overall efficiency of 0.6, per normal litre (1.204 g at 20 C)
    k = 0.4 / 1.4
    isentropic = 287.05 * 293.15 * ((13.5e5 / 101325) ** k - 1) / k / 0.6  # J/kg
    assert env.core.air_work == pytest.approx(isentropic * 101325e-3 / (287.05 * 293.15), rel=2e-3)


def test_env_compressor_cost_is_the_truck_air_systems():
    # One model: the env's price per normal litre is vehicle.air's compressor work.
    from truckroad_sim.vehicle.air import GAS_CONSTANT_AIR, AirSupply, compressor_work

    s, p_atm = AirSupply(), 101325.0
    kg_per_nl = p_atm * 1e-3 / (GAS_CONSTANT_AIR * s.temperature)
    work = compressor_work(s.cut_out + p_atm, p_atm, s.temperature, s.compressor_efficiency)
    truck = kg_per_nl * float(work)  # [J/NL]
    base = RideHeightEnv(version="v1", route_length=300.0).unwrapped.core.air_work
    assert base == pytest.approx(truck, rel=1e-12)
    assert 640.0 < base < 655.0  # the docstring's 648 J per normal litre
    # and the options still act: half the efficiency, twice the price
    half = RideHeightEnv(version="v1", route_length=300.0, compressor_efficiency=0.3)
    assert half.unwrapped.core.air_work == pytest.approx(2 * truck, rel=1e-12)


def test_bad_env_options_give_clear_errors():
    with pytest.raises(TypeError, match="unknown RideHeight arguments"):
        RideHeightEnv(speed=3)
    with pytest.raises(ValueError, match="version"):
        RideHeightEnv(version="v9")
    with pytest.raises(ValueError, match=r"weights: unknown terms \['fuel'\]"):
        RideHeightEnv(version="v1", weights={"fuel": 1.0})
    with pytest.raises(ValueError, match=r"weights\['bump'\] = -1"):
        RideHeightEnv(version="v1", weights={"bump": -1})
    with pytest.raises(ValueError, match="preview_points"):
        RideHeightEnv(version="v1", preview_points=5)
    with pytest.raises(ValueError, match="route_set"):
        RideHeightEnv(version="v1", route_set="test")
    with pytest.raises(ValueError, match="max_episode_steps"):
        RideHeightEnv(max_episode_steps=0)
    with pytest.raises(ValueError, match="ecu_hold_by_mode 'yes'"):
        RideHeightEnv(version="v1", ecu_hold_by_mode="yes")
    assert RideHeightEnv(version="v1", ecu_hold_by_mode=True).core.ctl.ecu.hold_by_mode
    env = RideHeightEnv(**V1_SHORT)
    assert not env.core.ctl.ecu.hold_by_mode  # off unless asked: the published v1
    with pytest.raises(ValueError, match="unknown keys"):
        env.reset(options={"rout": "smooth"})
    with pytest.raises(KeyError, match="unknown route 'v1-test-999'"):
        env.reset(options={"route": "v1-test-999"})


def test_step_after_truncation_is_a_clear_error():
    env = RideHeightEnv(max_episode_steps=3, **SHORT)
    env.reset(seed=0)
    for _ in range(3):
        *_, trunc, _ = env.step(2)
    assert trunc
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(2)
    env.reset(seed=0)
    env.step(2)


def test_preview_vector_env_equals_sync_vector_env_through_autoresets():
    """Seeding and the preview noise through autoresets: the batch vector env equals a
    SyncVectorEnv of single envs, observation for observation."""
    kw = {"version": "v1", "route_length": 120.0, "preview_range": 30.0, "preview_points": 8}
    n = 2
    venv = RideHeightVectorEnv(n, nthread=1, **kw)
    senv = gym.vector.SyncVectorEnv([lambda: RideHeightEnv(**kw) for _ in range(n)])
    o1, _ = venv.reset(seed=11)
    o2, _ = senv.reset(seed=11)
    assert o1.tobytes() == o2.tobytes()
    rng = np.random.default_rng(1)
    resets = 0
    for _ in range(160):
        a = rng.integers(0, 4, n)
        r1, r2 = venv.step(a), senv.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            assert np.array_equal(x, y)
        resets += int(r1[3].sum())
    assert resets >= 2
    # the preview is noisy: two seeds see different previews of the same road
    e1, e2 = RideHeightEnv(**kw), RideHeightEnv(**kw)
    spec = {"route": "v1-validation-000"}
    a, _ = e1.reset(seed=0, options=spec)
    b, _ = e2.reset(seed=1, options=spec)
    pv = slice(-16, -8)
    assert not np.array_equal(a[pv], b[pv])
    assert np.abs(a[pv] - b[pv]).max() < 60.0  # mm: noise, not a different road


def test_v1_routes_hide_the_answer():
    """Speed and class are drawn independently: on the frozen training routes the mean
    speed of rough (C, D) and smooth (A, B) stretches differs by under 10 %, every road
    type meets every class, and events and stops occur."""
    from truckroad_sim.env.routes import V1_SETS, realise, route_set

    rough, smooth = [], []
    kinds, stops = set(), 0
    for spec in route_set("train")[:60]:
        r = realise(spec, 3.7, 0.1)
        x = r.x_ctrl[:-1]
        v = np.diff(r.x_ctrl) / 0.1
        cls = np.array([r.class_at(xi) for xi in x])
        rough.append(v[cls >= 2])
        smooth.append(v[cls <= 1])
        kinds |= {e[1] for e in spec.events}
        stops += len(spec.stops)
    vr, vs = np.concatenate(rough).mean(), np.concatenate(smooth).mean()
    assert abs(vr - vs) / vs < 0.10
    assert kinds == {"pothole", "expansion_joint", "speed_bump", "railway_crossing"}
    assert stops > 0
    names = [s.name for k in V1_SETS for s in route_set(k)]
    seeds = [s.road_seed for k in V1_SETS for s in route_set(k)]
    assert len(set(names)) == len(names) and len(set(seeds)) == len(seeds)


def test_vector_env_without_autoreset_stops_finished_trucks():
    kw = {"route_length": 150.0}
    env = RideHeightVectorEnv(2, nthread=1, autoreset=False, **kw)
    env.reset(seed=0)
    lens = env.core.n_steps.copy()
    steps = 0
    while not env.finished.all():
        env.step(np.array([2, 2]))
        steps += 1
    assert steps == lens.max()
    # the truck that finished first was stepped exactly its route's steps
    assert (env.core.step_i == lens).all()


@pytest.mark.parametrize(
    ("action_type", "obs_mode"),
    [("relative", "features"), ("continuous", "raw")],
)
def test_variants_check_env(action_type, obs_mode):
    from gymnasium.utils.env_checker import check_env

    env = RideHeightEnv(action_type=action_type, obs_mode=obs_mode, **SHORT)
    check_env(env, skip_render_check=True)
    assert env.observation_space.dtype == np.float32
    assert np.isfinite(env.observation_space.low).all()
    assert np.isfinite(env.observation_space.high).all()


def test_seeded_rollouts_bit_identical():
    acts = np.random.default_rng(1).integers(0, 4, 150)
    o1, r1 = _rollout(RideHeightEnv(**SHORT), acts, 3)
    o2, r2 = _rollout(RideHeightEnv(**SHORT), acts, 3)
    assert o1.tobytes() == o2.tobytes()
    assert r1.tobytes() == r2.tobytes()
    o3, _ = _rollout(RideHeightEnv(**SHORT), acts, 4)
    assert o3.shape != o1.shape or o3.tobytes() != o1.tobytes()


def test_vector_env_equals_sync_vector_env():
    n = 3
    venv = RideHeightVectorEnv(n, nthread=2, **SHORT)
    senv = gym.vector.SyncVectorEnv([lambda: RideHeightEnv(**SHORT) for _ in range(n)])
    o1, _ = venv.reset(seed=5)
    o2, _ = senv.reset(seed=5)
    assert o1.tobytes() == o2.tobytes()
    rng = np.random.default_rng(0)
    resets = 0
    for _ in range(400):
        a = rng.integers(0, 4, n)
        r1, r2 = venv.step(a), senv.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            assert np.array_equal(x, y)
        assert r1[4].keys() == r2[4].keys()
        for k in r1[4]:
            assert np.array_equal(r1[4][k], r2[4][k]), k
        resets += int(r1[3].sum())
    assert resets >= 3  # autoreset (NEXT_STEP) was exercised


def test_make_and_make_vec():
    register_envs()
    env = gym.make(ENV_ID, **SHORT)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", **SHORT)
    assert isinstance(venv.unwrapped, RideHeightVectorEnv)
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (2, env.observation_space.shape[0])


def test_pickle_continues_identically():
    env = RideHeightEnv(**SHORT)
    env.reset(seed=2)
    for _ in range(30):
        env.step(0)
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(40):
        a = env.step(3)
        b = clone.step(3)
        assert a[0].tobytes() == b[0].tobytes()
        assert a[1] == b[1]


def test_frozen_route_replay_and_info_terms():
    env = RideHeightEnv()
    obs1, info = env.reset(seed=0, options={"route": "smooth"})
    assert info["route"] == "smooth"
    first = [env.step(0)[1] for _ in range(20)]
    obs2, _ = env.reset(seed=123, options={"route": "smooth"})
    second = [env.step(0)[1] for _ in range(20)]
    assert obs1.tobytes() == obs2.tobytes()
    assert first == second
    from truckroad_sim.env.routes import FROZEN_ROUTES

    spec = json.loads(json.dumps(FROZEN_ROUTES["smooth"].to_dict()))
    obs3, _ = env.reset(options={"route": spec})
    assert obs3.tobytes() == obs1.tobytes()
    assert [env.step(0)[1] for _ in range(20)] == first
    _, _, term, _trunc, info = env.step(0)
    for key in (
        "aero_energy_saved",
        "bump_hits",
        "near_miss",
        "level_change",
        "air_used",
        "reward_aero",
        "reward_bump",
        "reward_near_miss",
        "reward_level_change",
        "reward_air",
        "sim_diverged",
    ):
        assert key in info
    assert term is False
    assert isinstance(info["sim_diverged"], bool)


def test_route_end_is_truncation():
    env = RideHeightEnv(route_length=200.0)
    env.reset(seed=0)
    n = 0
    while True:
        _, _, term, trunc, info = env.step(2)
        n += 1
        assert not term
        if trunc:
            break
    assert n == env.route.n_steps
    assert not info["sim_diverged"]


def test_divergence_is_truncation_with_flag(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory
    env = RideHeightEnv(**SHORT)
    env.reset(seed=0)
    env.step(2)
    # Blow the state up: a huge chassis velocity makes the physics non-finite/absurd.
    env.core.batch.bind("qvel")[0, :] = 1e6
    _, _, term, trunc, info = env.step(2)
    assert not term
    assert trunc
    assert info["sim_diverged"] is True


def test_baseline_single_env_interface():
    """A baseline drives a single env through batch_info: on the fast smooth route the
    speed rule commands the lowest preset (the speed exceeds 75 km/h from the start)."""
    env = RideHeightEnv()
    pol = make_baseline("speed_rule", env)
    obs, info = env.reset(seed=0, options={"route": "smooth"})
    first = np.ones(1, dtype=bool)
    commands = []
    for _ in range(30):
        a = pol(obs[None], batch_info(info), first)
        assert a.shape == (1,) and env.action_space.contains(int(a[0]))
        first[:] = False
        obs, _, _, _, info = env.step(int(a[0]))
        commands.append(info["level_command"])
    assert commands[-1] == pytest.approx(env.level_values[0])


def test_baseline_sanity_smooth_and_rough():
    """Smooth: lowering saves energy and never hits. Rough: the lowered truck comes close
    to its bump stops (with the road-friendly laden dampers it no longer reaches them on
    this short route), the roughness-inhibited rule less often."""
    probe = RideHeightVectorEnv(1, nthread=1)
    res = {}
    for name in ("fixed_normal", "speed_rule", "speed_rule_inhibited"):
        pol = make_baseline(name, probe)
        for r in run_policy(pol, ["smooth", "rough"], 0, name=name, nthread=2):
            res[name, r.route] = r
    normal, rule = res["fixed_normal", "smooth"], res["speed_rule", "smooth"]
    assert rule.aero_saved > normal.aero_saved + 20e3  # J over 3 km
    assert rule.bump_hits == 0

    def closeness(r):
        return r.bump_hits + r.near_miss

    assert closeness(res["speed_rule", "rough"]) > 0
    assert closeness(res["fixed_normal", "rough"]) < closeness(res["speed_rule", "rough"])
    assert closeness(res["speed_rule_inhibited", "rough"]) < closeness(res["speed_rule", "rough"])
    assert not any(r.diverged for r in res.values())


@pytest.mark.skipif(not gl_available()[0], reason="no offscreen OpenGL context here")
def test_rgb_array_render(tmp_path):
    code = (
        "import numpy as np\n"
        "from truckroad_sim.env.ride_height import RideHeightEnv\n"
        "env = RideHeightEnv(render_mode='rgb_array', route_length=300.0, width=160, height=120)\n"
        "env.reset(seed=0); env.step(0)\n"
        "f = env.render()\n"
        "print(f.shape, f.dtype, int(f.std() > 1))\n"
    )
    # the same GL backend as the availability check above (MUJOCO_GL as this process has it):
    # with a context to be had, any failure of the env's rendering is a failure
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, f"rendering failed:\n{out.stderr}"
    assert out.stdout.split()[-1] == "1"
    assert "(120, 160, 3) uint8" in out.stdout


def test_import_does_not_pull_gymnasium_and_hook_registers():
    hook = (
        "import sys, json\n"
        "from truckroad_sim.env.registration import install_registration_hook, ENV_ID\n"
        "install_registration_hook()\n"
        "heavy = ('gymnasium', 'mujoco', 'can', 'cantools', 'torch', 'matplotlib')\n"
        "before = any(m.split('.')[0] in heavy for m in sys.modules)\n"
        "import gymnasium\n"
        "print(json.dumps([before, ENV_ID in gymnasium.registry]))\n"
    )
    out = subprocess.run([sys.executable, "-c", hook], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == [False, True]
    late = (
        "import gymnasium, json\n"
        "from truckroad_sim.env.registration import install_registration_hook, ENV_ID\n"
        "install_registration_hook()\n"
        "print(json.dumps(ENV_ID in gymnasium.registry))\n"
    )
    out = subprocess.run([sys.executable, "-c", late], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) is True


@pytest.mark.parametrize("hold_by_mode", [False, True])
def test_vectorised_ecu_matches_level_controller(hold_by_mode):
    """sim.truck.VectorLevelController decides the same valve pulses as
    vehicle.ecu.LevelController (the one rule, two schedules), driving and standing, with
    either hold rule."""
    from dataclasses import replace

    from truckroad_sim.sim.truck import VectorLevelController
    from truckroad_sim.vehicle.ecu import LevelController

    tm = truck_model("unladen")
    p, dv = tm.params, tm.derived
    ecu = replace(p.ecu, hold_by_mode=hold_by_mode)
    dt = float(tm.model.opt.timestep)
    rates = (dv.charge_rate_raise, dv.charge_rate_lower)
    ctl = LevelController(ecu, p.valve, rates, dt, level0=0.0)
    vec = VectorLevelController(1, ecu, p.valve, dt)
    vec.reset(0, 0.0, 0.0, rates)
    ids = np.zeros(1, dtype=np.int64)
    nsub = round(0.1 / dt)  # one control period, shorter than the valve dead time
    rng = np.random.default_rng(0)
    t = np.arange(0, 600.0, 0.01)
    level = 0.02 * np.sin(2 * np.pi * t / 97.0) + 0.004 * rng.standard_normal(t.size)
    mine = []
    rows = np.arange(0, nsub, vec.period)
    for c in range(t.size // rows.size):
        k = c * nsub
        moving = np.array([(c // 130) % 4 != 3])  # standing in every fourth 13 s block
        tgt = -0.025 if (c // 400) % 2 else 0.0
        vec.target[:] = tgt
        steps = k + rows
        before = (int(vec.p_start[0]), int(vec.p_stop[0]))
        vec.sample(ids, level[c * rows.size : (c + 1) * rows.size][None, :], steps[None, :], moving)
        after = (int(vec.p_start[0]), int(vec.p_stop[0]))
        if after != before:
            mine.append((*after, float(vec.p_rate[0])))
        sel = steps[steps > 0]
        ctl.scan(
            sel,
            level[c * rows.size : (c + 1) * rows.size][steps > 0],
            np.full(sel.size, moving[0]),
            np.full(sel.size, tgt),
            k + nsub,
        )
    ref = [(pl.start, pl.stop, pl.rate) for pl in ctl.pulses]
    assert len(ref) > 5
    assert mine == ref


def test_a_zero_dead_time_acts_one_step_after_the_sample_in_both_controllers():
    """A valve dead time of 0 s ("at once"): both controllers start a pulse on the step
    after the sample that decided it (a pulse cannot act on the step whose state decided
    it), and neither warns. A dead time off the step grid still warns, and says "1 step"
    (it said "1 steps")."""
    from dataclasses import replace

    from truckroad_sim.sim.truck import VectorLevelController
    from truckroad_sim.vehicle.ecu import LevelController

    tm = truck_model("unladen")
    p, dv = tm.params, tm.derived
    dt = float(tm.model.opt.timestep)
    rates = (dv.charge_rate_raise, dv.charge_rate_lower)
    valve = replace(p.valve, dead_time=0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        ctl = LevelController(p.ecu, valve, rates, dt, level0=-0.03)
        vec = VectorLevelController(1, p.ecu, valve, dt)
    vec.reset(0, -0.03, 0.0, rates)
    steps = ctl.samples_in(0, round(1.0 / dt))
    ctl.scan(steps, np.full(steps.size, -0.03), np.ones(steps.size, bool), np.zeros(steps.size),
             steps[-1] + 1)  # fmt: skip
    first = steps[steps > 0][:1]
    vec.sample(np.zeros(1, np.int64), np.full((1, 1), -0.03), first[None, :], np.ones(1, bool))
    pulse = ctl.pulses[0]
    assert pulse.start == pulse.decided_at + 1 == first[0] + 1 == vec.p_start[0]
    with pytest.warns(UserWarning, match=r"runs at 0.002 s \(1 step\);"):
        VectorLevelController(1, p.ecu, replace(p.valve, dead_time=0.0013), dt)


def test_hold_by_mode_lets_the_standstill_logic_act_after_its_own_hold():
    """A correction decided while driving, then the truck stops with the level 20 mm off:
    by default the ECU waits out the driving hold (hold_factor * tau_drive after the pulse
    ends); with hold_by_mode the standstill hold (hold_factor * tau_standstill) only."""
    from dataclasses import replace

    from truckroad_sim.vehicle.ecu import LevelController

    tm = truck_model("unladen")
    p, dv = tm.params, tm.derived
    dt = float(tm.model.opt.timestep)
    rates = (dv.charge_rate_raise, dv.charge_rate_lower)
    first_standstill_pulse = {}
    for mode in (False, True):
        ecu = replace(p.ecu, hold_by_mode=mode)
        ctl = LevelController(ecu, p.valve, rates, dt, level0=-0.02)
        steps = ctl.samples_in(0, round(30.0 / dt))
        t = steps * dt
        moving = t < 1.0  # drives for 1 s, then stands
        level = np.full(steps.size, -0.02)  # 20 mm low throughout (no physics here)
        i, end = 0, steps[-1] + 1
        while i < steps.size:  # as a driver does: each cut at a pulse start, go on from it
            valid, _, _ = ctl.scan(steps[i:], level[i:], moving[i:], np.zeros(steps.size - i), end)
            i = int(np.searchsorted(steps, valid))
        drive_pulse = ctl.pulses[0]
        assert drive_pulse.decided_at * dt < 1.0  # decided while driving
        later = [pl for pl in ctl.pulses if pl.decided_at * dt >= 1.0]
        first_standstill_pulse[mode] = later[0].decided_at - drive_pulse.stop
    hold_drive = round(p.ecu.hold_factor * p.ecu.tau_drive / dt)
    hold_stand = round(p.ecu.hold_factor * p.ecu.tau_standstill / dt)
    per = round(p.ecu.period / dt)  # the first ECU sample at or after the hold's end
    assert hold_drive <= first_standstill_pulse[False] < hold_drive + per
    assert hold_stand <= first_standstill_pulse[True] < hold_stand + per


@pytest.mark.parametrize("hold_by_mode", [False, True])
def test_chunk_ecu_scan_decides_as_sample(hold_by_mode):
    """env.core.ChunkLevelController.scan (a whole agent step at once) decides the same
    pulses and ends in the same filter state, to the bit, as VectorLevelController.sample
    (fed one 0.1 s chunk at a time), for two trucks that drive, stop and change target,
    with either hold rule."""
    from dataclasses import replace

    from truckroad_sim.env.core import ChunkLevelController
    from truckroad_sim.sim.truck import VectorLevelController

    tm = truck_model("unladen")
    p, dv = tm.params, tm.derived
    ecu = replace(p.ecu, hold_by_mode=hold_by_mode)
    dt = float(tm.model.opt.timestep)
    rates = (dv.charge_rate_raise, dv.charge_rate_lower)
    ref = VectorLevelController(2, ecu, p.valve, dt)
    new = ChunkLevelController(2, ecu, p.valve, dt)
    ids = np.arange(2)
    for c in (ref, new):
        c.reset(0, 0.0, 0.0, rates)
        c.reset(1, 0.01, 0.0, rates)
    rng = np.random.default_rng(1)
    per = round(0.1 / dt)
    rows = np.arange(0, 10 * per, ref.period)  # one 1 s agent step
    seen_ref, seen_new = set(), set()
    for step in range(300):
        k = step * 10 * per
        t = (k + rows) * dt
        level = 0.03 * np.sin(2 * np.pi * t / np.array([[53.0], [71.0]]))
        level = level + 0.004 * rng.standard_normal(level.shape)
        # truck 1 stands still in every third 10 s block; truck 0 changes target
        moving = np.ones((2, rows.size), dtype=bool)
        moving[1] = (step // 10) % 3 != 2
        moving[1, : rows.size // 2] &= step % 7 != 3  # and a mixed agent step now and then
        tgt = -0.025 if (step // 40) % 2 else 0.0
        ref.target[:] = tgt
        new.target[:] = tgt
        for c in range(10):
            sl = slice(c * per // ref.period, (c + 1) * per // ref.period)
            ref.sample(ids, level[:, sl], k + rows[None, sl].repeat(2, 0), moving[:, sl.start])
            for i in ids:
                seen_ref.add((int(ref.p_start[i]), int(ref.p_stop[i]), float(ref.p_rate[i]), i))
        for mask, start, stop, rate in new.scan(ids, level, k + rows[None, :].repeat(2, 0), moving):
            for i in np.flatnonzero(mask):
                seen_new.add((int(start[i]), int(stop[i]), float(rate[i]), i))
        np.testing.assert_array_equal(new.y, ref.y)
        np.testing.assert_array_equal(new.busy, ref.busy)
    seen_ref.discard((0, 0, 0.0, 0))
    seen_ref.discard((0, 0, 0.0, 1))
    assert len(seen_new) > 10
    assert seen_new == seen_ref


def test_decision_period_sums_control_periods_exactly():
    """An agent step of 1 s is 10 control periods: the same level schedule at 0.1 s and at
    1 s gives the same costs (summed, to 1e-12 relative) and the same valve pulses; a
    decision period that is no whole number of control periods is a clear error."""
    from truckroad_sim.env.ride_height import COST_UNITS

    totals = []
    for dp in (0.1, 1.0):
        env = RideHeightEnv(version="v1", route_length=300.0, decision_period=dp)
        env.reset(seed=3)
        acc = dict.fromkeys(COST_UNITS, 0.0)
        pulses = set()
        while True:
            t = env.core.step_i[0] * 0.1
            _, _, _, trunc, info = env.step(0 if 5 <= t < 15 else (3 if t >= 25 else 1))
            for key, (cost_key, *_rest) in COST_UNITS.items():
                acc[key] += info[cost_key]
            pulses.add((int(env.core.ctl.p_start[0]), int(env.core.ctl.p_stop[0])))
            if trunc:
                break
        totals.append((acc, pulses))
    (a, pa), (b, pb) = totals
    assert pa == pb and len(pa) >= 2
    for key in COST_UNITS:
        assert b[key] == pytest.approx(a[key], rel=1e-12, abs=1e-15), key
    for bad in (0.15, 0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="decision_period"):
            RideHeightEnv(version="v1", decision_period=bad)


@pytest.mark.parametrize("decision_period", [0.1, 1.0])
def test_env_at_fixed_level_equals_simulate(decision_period):
    """The env drives the truck through simulate()'s pieces: at a fixed commanded level an
    episode equals simulate() on the same road and speed (both with the model's RK4 at
    2 ms), at 0.1 s and at 1 s per agent step. Not bit-identical only because
    the route's front-axle positions come from its speed profile by interpolation (their
    steps agree with v dt to 3e-13 m): the levels agree to 1e-9 m (measured 3e-13 m) and
    the ECU decides the same valve pulses to the step."""
    from truckroad_sim.env.routes import RouteSpec
    from truckroad_sim.sim import simulate

    spec = RouteSpec("cmp", ((300.0, "D", 40 / 3.6),), "laden_40t", road_seed=4, wobble=0.0)
    env = RideHeightEnv(levels=("NL2", "normal"), decision_period=decision_period)
    assert env.core.dt == 0.002  # the model's own RK4 step, as simulate()
    env.reset(seed=0, options={"route": spec})
    route = env.route
    levels, hits = [], 0
    while True:
        _, _, _, trunc, info = env.step(0)  # NL2 from the first step on
        levels.append(info["level"])
        hits += info["bump_hits"]
        if trunc:
            break
    n = len(levels)
    per_step = round(decision_period / env.core.dt)  # physics steps per agent step
    assert n == -(-route.n_steps * 50 // per_step)
    v = float(np.diff(route.x_ctrl).mean() / 0.1)
    assert np.ptp(np.diff(route.x_ctrl)) < 1e-9  # constant speed
    dur = route.n_steps * 0.1
    drive = simulate(
        route, v, truck_model("laden_40t"), start=route.x_ctrl[0], duration=dur, level="NL2"
    )
    ref = [drive.level[i * per_step : (i + 1) * per_step].mean() for i in range(n)]
    np.testing.assert_allclose(ref, levels, rtol=0, atol=1e-9)
    ctl = env.core.ctl
    pulses = drive.meta["valve_pulses"]
    assert len(pulses) >= 1  # the ECU lowered to NL2
    last = pulses[-1]
    assert round(last[0] / env.core.dt) == ctl.p_start[0]
    assert round(last[1] / env.core.dt) == ctl.p_stop[0]
    assert last[2] == ctl.p_rate[0]


def test_cli_env_routes_and_evaluate(tmp_path, capsys):
    import argparse

    from truckroad_sim.cli import env as cli_env

    parser = argparse.ArgumentParser()
    cli_env.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["env", "routes"])
    assert args.func(args) == 0
    assert "test-11" in capsys.readouterr().out
    out_json = tmp_path / "eval.json"
    argv = ["env", "evaluate", "--routes", "smooth", "--policies", "fixed_normal", "--seeds", "0"]
    args = parser.parse_args([*argv, "--json", str(out_json)])
    assert args.func(args) == 0
    data = json.loads(out_json.read_text())
    assert data["summary"][0]["policy"] == "fixed_normal"
    assert data["runs"][0]["bump_hits"] == 0


@pytest.mark.slow
def test_held_out_evaluation_orders_baselines():
    """Full study (about 10 min on 2 cores): 12 held-out 5 km routes."""
    from truckroad_sim.env.evaluate import TEST_ROUTES, evaluate, summarise

    rows = {
        r["policy"]: r
        for r in summarise(
            evaluate(("fixed_normal", "speed_rule", "speed_rule_inhibited", "oracle"), TEST_ROUTES)
        )
    }
    assert rows["speed_rule"]["aero_MJ_per_100km"] > rows["fixed_normal"]["aero_MJ_per_100km"]
    assert rows["speed_rule_inhibited"]["hits_per_100km"] < rows["speed_rule"]["hits_per_100km"]
    assert rows["oracle"]["hits_per_100km"] < rows["speed_rule_inhibited"]["hits_per_100km"]


def test_dp_schedule_is_the_exhaustive_optimum():
    """The bound's DP finds the best schedule under change cost and jump limit (checked
    against all 3^6 schedules)."""
    import itertools

    from truckroad_sim.env.bound import dp_schedule

    rng = np.random.default_rng(3)
    for _ in range(5):
        gains = rng.normal(size=(3, 6))
        cost = float(rng.uniform(0, 1))
        sched, obj = dp_schedule(gains, cost, max_jump=1)
        best = -np.inf
        for s in itertools.product(range(3), repeat=6):
            if any(abs(a - b) > 1 for a, b in itertools.pairwise(s)):
                continue
            v = sum(gains[lv, i] for i, lv in enumerate(s))
            v -= cost * sum(a != b for a, b in itertools.pairwise(s))
            best = max(best, v)
        assert obj == pytest.approx(best, abs=1e-12)
        v = gains[sched, np.arange(6)].sum() - cost * np.count_nonzero(np.diff(sched))
        assert v == pytest.approx(obj, abs=1e-12)
        assert np.abs(np.diff(sched)).max(initial=0) <= 1


def test_cli_env_evaluate_v1_prints_return_with_interval(tmp_path, capsys):
    import argparse

    from truckroad_sim.cli import env as cli_env

    parser = argparse.ArgumentParser()
    cli_env.register(parser.add_subparsers(dest="command", required=True))
    out_json = tmp_path / "eval.json"
    argv = ["env", "evaluate", "--version", "v1", "--routes", "v1-validation", "--count", "2"]
    argv += ["--policies", "fixed_normal,fixed_highest", "--json", str(out_json)]
    args = parser.parse_args(argv)
    assert args.func(args) == 0
    cap = capsys.readouterr()
    assert "return/route [95% CI]" in cap.out
    assert "best - next" in cap.out
    assert "env-steps" in cap.err and "ETA" in cap.err  # progress on stderr
    data = json.loads(out_json.read_text())
    rows = {r["policy"]: r for r in data["summary"]}
    assert rows["fixed_normal"]["runs"] == 2
    lo, hi = rows["fixed_normal"]["return_ci"]
    assert lo <= rows["fixed_normal"]["return"] <= hi
    # the return is the sum of the weighted cost terms over the run
    for run in data["runs"]:
        terms = sum(v for k, v in run["totals"].items() if k.startswith("reward_"))
        assert run["reward"] == pytest.approx(terms, rel=1e-9, abs=1e-9)


def test_sim_driver_and_env_import_no_private_names_across_modules():
    """The sim driver modules and the env package use only public names of other modules
    (the split of sim/simulate.py: batch.py once imported _Run, _truck_model and
    _warning_names)."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "src" / "truckroad_sim"
    files = [root / "sim" / f for f in ("simulate.py", "batch.py", "run.py", "truck.py")]
    files += [root / "sim" / "equilibrium.py", *sorted((root / "env").glob("*.py"))]
    files.append(root / "cli" / "env.py")
    bad = []
    for f in files:
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("truckroad"):
                bad += [f"{f.name}: {a.name}" for a in node.names if a.name.startswith("_")]
    assert not bad, bad


def test_bound_contains_its_candidates_and_replays_them_exactly():
    """On two short v1 drives: the bound is >= every fixed preset and every candidate
    policy per route (they are among its simulated schedules), a candidate's realised
    schedule replayed gives its return to the bit, and check() flags a run above it."""
    from dataclasses import replace

    from truckroad_sim.env.bound import _Schedule, clairvoyant_bound
    from truckroad_sim.env.routes import RouteSpec

    routes = [
        RouteSpec("b", ((450.0, "B", 84 / 3.6),), "unladen", road_seed=1, wobble=0.0),
        RouteSpec("bd", ((250.0, "A", 80 / 3.6), (250.0, "D", 70 / 3.6)), "laden_40t", 2),
    ]
    probe = RideHeightVectorEnv(1, nthread=1, version="v1")
    rule = make_baseline("speed_rule", probe, lower_above=70.0, raise_below=60.0)
    res = run_policy(rule, routes, 0, name="rule", nthread=1, trace=True, version="v1")
    bound = clairvoyant_bound(
        routes, sections=(100.0,), leads=(3.0,), splice=5, traces=res, nthread=1, version="v1",
        verify=True,
    )  # fmt: skip
    assert bound.candidates[:1] == ("rule",)
    # (the rule lowers at once and stays low here: its run also serves as preset 0)
    assert {"fixed:1", "fixed:2", "fixed:3", "dp:100m:3s", "splice"} <= set(bound.candidates)
    assert (bound.returns[None, :] >= bound.scores).all()
    # a candidate scores its trace's reward sum (not its run's reward copied in): equal
    # to the run's return up to the summation order
    np.testing.assert_allclose(bound.scores[0], [r.reward for r in res], rtol=0, atol=1e-9)
    assert bound.check(res) == []
    assert (bound.gain_over(["rule"]) >= 0).all()
    again = run_policy(
        _Schedule([r.trace["action"] for r in res]), routes, 0, nthread=1, version="v1"
    )
    assert [r.reward for r in again] == [r.reward for r in res]
    above = [replace(res[0], reward=float(bound.returns[0]) + 0.01)]
    assert [v["route"] for v in bound.check(above)] == ["b"]


@pytest.mark.slow
def test_clairvoyant_bound_is_above_every_baseline_on_test_routes():
    """The clairvoyant bound on the 40 v1 test routes (about 30 min on 2 cores), with
    only the fixed presets' runs passed in (its DP inputs): per route and in mean it is
    >= every baseline, the tuned dock-aware rules and the random one, none of which is
    among its candidates; its schedules replay to it (verify)."""
    from truckroad_sim.env.bound import clairvoyant_bound
    from truckroad_sim.env.evaluate import evaluate, route_names
    from truckroad_sim.env.tune import tuned_params

    routes = route_names("v1-test")
    rules = ("speed_rule", "speed_rule_inhibited", "level_roughness_rule", "dock_approach")
    params = {p: tuned_params(p) for p in rules}
    fixed = ("fixed_normal", "fixed_lowest", "fixed_highest")
    names = (*fixed, "dock_at_stop", *rules)
    res = evaluate(names, routes, (0,), nthread=2, params=params, trace=True, version="v1")
    given = [r for r in res if r.policy in fixed]
    bound = clairvoyant_bound(routes, traces=given, nthread=2, version="v1", verify=True)
    res += evaluate(("random",), routes, (0,), nthread=2, version="v1")
    assert bound.check(res) == []
    for name in (*names, "random"):
        mine = np.array([r.reward for r in res if r.policy == name])
        assert bound.returns.mean() >= mine.mean(), name
    assert (bound.returns[None, :] >= bound.scores).all()


def test_core_sosfilt_equals_scipy_to_the_bit():
    """The core's direct call of scipy's sosfilt kernel gives scipy.signal.sosfilt's
    output and final state exactly, for the band-pass and the ISO 2631-1 Wk filter."""
    import scipy.signal

    from truckroad_sim.env.core import _sosfilt_rows, wk_sos

    rng = np.random.default_rng(2)
    for sos in (
        scipy.signal.butter(4, (0.5, 5.0), "bandpass", fs=100.0, output="sos"),
        wk_sos(500.0),
    ):
        x = rng.standard_normal((3, 257))
        zi = rng.standard_normal((3, sos.shape[0], 2))
        y, zo = _sosfilt_rows(sos, x, zi)
        y_ref, zo_ref = scipy.signal.sosfilt(sos, x, axis=-1, zi=zi.transpose(1, 0, 2))
        np.testing.assert_array_equal(y, y_ref)
        np.testing.assert_array_equal(zo, zo_ref.transpose(1, 0, 2))


def test_tune_grids_contain_never_lower_and_resume(tmp_path, monkeypatch):
    """Every rule's grid starts with a point that never leaves normal level on the v1
    routes (so a tuned rule scores >= fixed_normal on validation); the grid search
    resumes from its JSON without driving scored points again."""
    import truckroad_sim.env.tune as tune_mod
    from truckroad_sim.env.routes import RouteSpec

    route = RouteSpec("m", ((500.0, "A", 88 / 3.6),), "unladen", road_seed=5, wobble=0.0)
    probe = RideHeightVectorEnv(1, nthread=1, version="v1")
    ref = run_policy(make_baseline("fixed_normal", probe), [route], 0, nthread=1, version="v1")
    for name, grid in tune_mod.GRIDS.items():
        pol = make_baseline(name, probe, **grid[0])
        got = run_policy(pol, [route], 0, nthread=1, version="v1")
        assert got[0].reward == ref[0].reward, name
        assert got[0].level_changes == 0, name
    small = {"speed_rule": tune_mod.GRIDS["speed_rule"][:2]}
    monkeypatch.setattr(tune_mod, "GRIDS", small)
    calls = []
    real = tune_mod.run_policy
    monkeypatch.setattr(tune_mod, "run_policy", lambda *a, **k: calls.append(1) or real(*a, **k))
    path = tmp_path / "tune.json"
    kw = {"routes": [route.name], "nthread": 1, "resume": path, "route_length": 300.0}
    monkeypatch.setattr(tune_mod, "route_names", lambda which, count=None: (route.name,))
    monkeypatch.setattr("truckroad_sim.env.evaluate.frozen_route", lambda name: route)
    out = tune_mod.tune(("speed_rule",), **kw)
    assert len(calls) == 3  # fixed_normal and two grid points
    again = tune_mod.tune(("speed_rule",), **kw)
    assert len(calls) == 3 and again["speed_rule"] == out["speed_rule"]
    assert out["speed_rule"]["return"] >= out["fixed_normal"]
    src = tune_mod.format_tuned(out, ("speed_rule",))
    ns: dict = {"math": __import__("math"), "Any": object}
    exec(src, ns)  # the printed TUNED block is valid Python with the best point
    assert ns["TUNED"]["speed_rule"] == out["speed_rule"]["best"]


def test_split_step_re_runs_a_truck_whose_pulse_starts_before_the_split():
    """Vector core: truck 0's ECU is busy for 0.2 s more and then due a pulse (the step is
    rolled in two parts, split at that pulse's start); truck 1 decides a pulse at its
    first sample, which starts before the split. Truck 1 still gets the same physics and
    pulses as a single env in the same state."""
    from truckroad_sim.env.routes import RouteSpec

    spec = RouteSpec("s", ((400.0, "C", 60 / 3.6),), "unladen", road_seed=3, wobble=0.0)
    venv = RideHeightVectorEnv(2, nthread=1, version="v1")
    env = RideHeightEnv(version="v1")
    venv.reset(seed=0, options={"route": spec})
    env.reset(seed=1, options={"route": spec})
    for _ in range(12):  # past the start, no pulse pending
        venv.step(np.full(2, 2))
        env.step(2)
    vc, sc = venv.core.ctl, env.core.ctl
    k0 = int(venv.core.k[0])
    assert k0 == env.core.k[0] and (vc.p_stop <= k0).all() and sc.p_stop[0] <= k0
    vc.busy[0], vc.y[0] = k0 + 100, vc.target[0] + 0.02  # due at its first free sample
    nl2 = float(env.level_values[1])  # truck 1 is commanded NL2 (-25 mm) in this step
    for c in (vc, sc):  # just inside NL2's dead band; the level (near 0) pulls it out
        j = 1 if c is vc else 0
        c.busy[j] = 0
        c.y[j] = nl2 + c.ecu.deadband_drive - 1e-6
    _, rv, *_, iv = venv.step(np.array([2, 1]))
    _, rs, *_, is_ = env.step(1)
    assert rv[1] == rs
    assert iv["level"][1] == is_["level"]
    assert (int(vc.p_start[1]), int(vc.p_stop[1])) == (int(sc.p_start[0]), int(sc.p_stop[0]))
    assert k0 < vc.p_start[1] < k0 + 175  # the case in question: a pulse before the split
    assert k0 + 175 <= vc.p_start[0]  # truck 0's pulse, where the split was


def test_a_routes_run_does_not_depend_on_the_routes_beside_it():
    # run_policy reset sub-env i with seed + i, so the preview noise of a route (and a
    # preview agent's return on it) changed with its place in the list: evaluating two
    # test routes did not reproduce their runs in the 40-route test set
    from truckroad_sim.env.evaluate import episode_seeds

    kw = {"version": "v1", "preview_range": 30.0, "preview_points": 20, "max_episode_steps": 40}
    probe = RideHeightEnv(**kw)
    a, b = (probe.feature_names.index(f"preview_{k}") for k in (18, 19))

    def noisy(obs, info, first):  # acts on the noise of two preview points
        return np.where(obs[:, b] > obs[:, a], 0, 2)

    pair = run_policy(noisy, ["v1-test-001", "v1-test-002"], seed=3, nthread=1, **kw)
    alone = run_policy(noisy, ["v1-test-002"], seed=3, nthread=1, **kw)
    assert pair[1].reward == alone[0].reward
    assert pair[1].totals == alone[0].totals
    other = run_policy(noisy, ["v1-test-002"], seed=4, nthread=1, **kw)
    assert other[0].reward != alone[0].reward  # the noise does reach the policy
    s = episode_seeds(3, ["v1-test-001", "v1-test-002", "v1-test-001"])
    assert s[0] == s[2] != s[1]
    # the random baseline draws per episode too (its draws were shared by all routes)
    probe = RideHeightVectorEnv(1, nthread=1, **kw)
    runs = {}
    for routes in (["v1-test-001", "v1-test-002"], ["v1-test-002"]):
        rand = make_baseline("random", probe, seed=3)
        runs[len(routes)] = run_policy(rand, routes, seed=3, nthread=1, **kw)[-1].reward
    assert runs[1] == runs[2]
