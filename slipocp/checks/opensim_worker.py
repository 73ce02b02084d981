"""The OpenSim side of the independent checks, run in its own process.

Why a separate process: the PyPI ``opensim`` 4.6 wheel ships its own ``libcasadi`` (for Moco),
which clashes with the ``casadi`` wheel slipocp uses - whichever is imported second fails with an
undefined symbol.  So nothing in slipocp imports ``opensim`` next to ``casadi``: the parent
(:mod:`slipocp.checks.opensim`) writes a JSON request and runs ``python -m slipocp.checks.opensim_worker
REQUEST RESPONSE``; this module imports only ``opensim`` and ``numpy``.

Requests (``kind``):

* ``facts``: total mass, bodies (mass), coordinates (range, default), joints; body origins, rotations and
  markers in ground at given poses (``poses``: list of name -> value) - the round-trip check;
* ``id_tool``: the InverseDynamicsTool on a run folder's files (coordinates .mot, grf.xml);
* ``muscle_paths``: every muscle's length and moment arms (about the coordinates asked for) at given
  coordinate values (``q``: name -> list, radians / metres), by ``GeometryPath`` and
  ``Muscle.computeMomentArm`` - the muscle-geometry check (:mod:`slipocp.checks.muscle_paths`);
* ``simm_spline``: OpenSim's ``SimmSpline`` through (``x``, ``y``) evaluated at ``at``;
* ``degroote_curves``: ``DeGrooteFregly2016Muscle``'s own curves (active and passive force-length,
  force-velocity, tendon force-length) at given arguments and its activation derivative at
  (activation, excitation) pairs - the reference of the muscle-dynamics tests;
* ``inverse_dynamics``: generalised forces from OpenSim's ``InverseDynamicsSolver`` at given
  (t, q, u, udot) samples, with the run's ``grf.xml`` (+ its ``grf.mot``) as ExternalLoads and every
  force of the model's ForceSet (muscles) switched off - net joint moments, as slipocp's RNEA.
"""
from __future__ import annotations

import json
import os
import sys


def _coordinate_q_index(model, state) -> dict:
    """Coordinate name -> index in the state's Q (= U for these joints): found by setting each
    coordinate alone (the SWIG wrapper of ``getCoordinatesInMultibodyTreeOrder`` is unusable)."""
    cs = model.getCoordinateSet()
    out = {}
    for i in range(cs.getSize()):
        c = cs.get(i)
        before = [state.getQ().get(k) for k in range(state.getNQ())]
        c.setValue(state, c.getValue(state) + 0.125, False)
        after = [state.getQ().get(k) for k in range(state.getNQ())]
        c.setValue(state, c.getValue(state) - 0.125, False)
        changed = [k for k in range(len(after)) if abs(after[k] - before[k]) > 1e-12]
        if len(changed) != 1:
            raise RuntimeError(f"coordinate {c.getName()} moves {len(changed)} state entries")
        out[c.getName()] = changed[0]
    return out


def _set_state(model, state, values: dict, speeds: dict) -> None:
    cs = model.getCoordinateSet()
    for i in range(cs.getSize()):
        c = cs.get(i)
        c.setValue(state, float(values.get(c.getName(), 0.0)), False)
        c.setSpeedValue(state, float(speeds.get(c.getName(), 0.0)))


def facts(req: dict) -> dict:
    import opensim as osim

    model = osim.Model(req["osim"])
    state = model.initSystem()
    cs = model.getCoordinateSet()
    coords = {}
    for i in range(cs.getSize()):
        c = cs.get(i)
        coords[c.getName()] = {"range": [c.getRangeMin(), c.getRangeMax()], "default": c.getDefaultValue(),
                               "joint": c.getJoint().getName(), "rotational": c.getMotionType() == 1}
    bodies = {}
    bs = model.getBodySet()
    for i in range(bs.getSize()):
        b = bs.get(i)
        bodies[b.getName()] = {"mass": b.getMass()}
    poses = []
    for pose in req.get("poses", []):
        _set_state(model, state, pose, {})
        model.realizePosition(state)
        origins = {bs.get(i).getName(): list(bs.get(i).getPositionInGround(state).to_numpy())
                   for i in range(bs.getSize())}
        ms = model.getMarkerSet()
        markers = {ms.get(i).getName(): list(ms.get(i).getLocationInGround(state).to_numpy())
                   for i in range(ms.getSize())}
        rotations = {}
        for i in range(bs.getSize()):
            m = bs.get(i).getTransformInGround(state).R().asMat33()
            rotations[bs.get(i).getName()] = [[m.get(r, c) for c in range(3)] for r in range(3)]
        poses.append({"body_origins": origins, "body_rotations": rotations, "markers": markers})
    js = model.getJointSet()
    return {"total_mass": model.getTotalMass(state), "bodies": bodies, "coordinates": coords,
            "joints": [js.get(i).getName() for i in range(js.getSize())], "poses": poses,
            "gravity": list(model.getGravity().to_numpy())}


def inverse_dynamics(req: dict) -> dict:
    """Net generalised forces at each sample: OpenSim's InverseDynamicsSolver (the solver the
    InverseDynamicsTool runs) with exact accelerations, so no spline differentiation enters."""
    import opensim as osim

    model = osim.Model(req["osim"])
    fs = model.getForceSet()
    for i in range(fs.getSize()):   # muscles and any other model force off: net moments only
        fs.get(i).set_appliesForce(False)
    if req.get("external_loads"):
        loads = osim.ExternalLoads(req["external_loads"], True)
        model.addModelComponent(loads)
    state = model.initSystem()
    index = _coordinate_q_index(model, state)
    solver = osim.InverseDynamicsSolver(model)
    names = list(index)
    out = {n: [] for n in names}
    for k, t in enumerate(req["t"]):
        state.setTime(float(t))
        _set_state(model, state, {n: v[k] for n, v in req["q"].items()}, {n: v[k] for n, v in req["u"].items()})
        model.realizeVelocity(state)
        udot = osim.Vector(state.getNU(), 0.0)
        for n, i in index.items():
            udot.set(i, float(req["udot"].get(n, [0.0] * len(req["t"]))[k]))
        tau = solver.solve(state, udot)
        for n, i in index.items():
            out[n].append(tau.get(i))
    return {"t": list(req["t"]), "generalized_forces": out}


def id_tool(req: dict) -> dict:
    """OpenSim's InverseDynamicsTool on files, as a user runs it in the GUI: the model, a coordinates
    .mot (its accelerations from OpenSim's own splines, no low-pass filter) and an ExternalLoads .xml;
    forces of the model's ForceSet (muscles) excluded."""

    import opensim as osim

    tool = osim.InverseDynamicsTool()
    model = osim.Model(req["osim"])
    tool.setModel(model)
    tool.setCoordinatesFileName(req["coordinates"])
    tool.setExternalLoadsFileName(req["external_loads"])
    tool.setLowpassCutoffFrequency(-1.0)
    tool.setStartTime(float(req["t0"]))
    tool.setEndTime(float(req["t1"]))
    excluded = osim.ArrayStr()
    excluded.append("All")
    tool.setExcludedForces(excluded)
    tool.setResultsDir(req["results_dir"])
    tool.setOutputGenForceFileName("inverse_dynamics.sto")
    if not tool.run():
        raise RuntimeError("InverseDynamicsTool.run() returned false")
    table = osim.TimeSeriesTable(os.path.join(req["results_dir"], "inverse_dynamics.sto"))
    labels = list(table.getColumnLabels())
    cols = {lab: list(table.getDependentColumn(lab).to_numpy()) for lab in labels}
    return {"t": list(table.getIndependentColumn()), "columns": cols}


def _log_beside(folder: str) -> None:
    """OpenSim's log file into ``folder`` (the request's temporary folder), never the user's data
    folder: the Logger opens ``opensim.log`` in the working directory at its first message, and
    loading a model changes the working directory to the model's folder while it reads it - so the
    log of every check landed beside the input .osim.  The file sink is set before anything logs."""
    import opensim as osim

    logger = getattr(osim, "Logger", None)
    if logger is None:          # OpenSim < 4.2: no Logger API; the parent runs us in a temporary cwd
        return
    try:
        logger.removeFileSink()
        logger.addFileSink(os.path.join(folder, "opensim.log"))
    except (AttributeError, RuntimeError):
        pass


def muscle_paths(req: dict) -> dict:
    """Lengths [m] and moment arms [m] of every muscle at each sample of ``q``."""
    import opensim as osim

    model = osim.Model(req["osim"])
    state = model.initSystem()
    muscles = model.getMuscles()
    cs = model.getCoordinateSet()
    n = len(next(iter(req["q"].values())))
    names = [muscles.get(i).getName() for i in range(muscles.getSize())]
    lengths = {m: [] for m in names}
    arms = {m: {c: [] for c in req["moment_arms"].get(m, [])} for m in names}
    for k in range(n):
        _set_state(model, state, {c: v[k] for c, v in req["q"].items()}, {})
        model.realizeVelocity(state)
        for i, m in enumerate(names):
            mu = muscles.get(i)
            lengths[m].append(mu.getLength(state))
            for c in arms[m]:
                arms[m][c].append(mu.computeMomentArm(state, cs.get(c)))
    return {"muscles": names, "lengths": lengths, "moment_arms": arms}


def simm_spline(req: dict) -> dict:
    import opensim as osim

    f = osim.SimmSpline()
    for xi, yi in zip(req["x"], req["y"]):
        f.addPoint(float(xi), float(yi))
    return {"values": [f.calcValue(osim.Vector(1, float(a))) for a in req["at"]]}


def degroote_curves(req: dict) -> dict:
    """The reference implementation's curves at the arguments asked for (OpenSim 4 Moco's
    ``DeGrooteFregly2016Muscle``, default properties except ``activation_dynamics_smoothing``)."""
    import opensim as osim

    m = osim.DeGrooteFregly2016Muscle()
    out = {"active_force_length": [m.calcActiveForceLengthMultiplier(x) for x in req["fiber_length"]],
           "passive_force_length": [m.calcPassiveForceMultiplier(x) for x in req["fiber_length"]],
           "force_velocity": [m.calcForceVelocityMultiplier(v) for v in req["fiber_velocity"]],
           "force_velocity_inverse": [m.calcForceVelocityInverseCurve(f) for f in req["force_velocity"]],
           "tendon_force_length": [m.calcTendonForceMultiplier(x) for x in req["tendon_length"]],
           "defaults": {"activation_time_constant": m.get_activation_time_constant(),
                        "deactivation_time_constant": m.get_deactivation_time_constant(),
                        "activation_dynamics_smoothing": m.get_activation_dynamics_smoothing(),
                        "passive_fiber_strain_at_one_norm_force": m.get_passive_fiber_strain_at_one_norm_force(),
                        "tendon_strain_at_one_norm_force": m.get_tendon_strain_at_one_norm_force(),
                        "fiber_damping": m.get_fiber_damping(),
                        "min_norm_fiber_length": m.getMinNormalizedFiberLength()}}
    # activation dynamics: a one-muscle model, its state derivative at each (a, e)
    model = osim.Model()
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1))
    model.addBody(body)
    joint = osim.SliderJoint("j", model.getGround(), body)
    model.addJoint(joint)
    mus = osim.DeGrooteFregly2016Muscle()
    mus.setName("m")
    mus.set_activation_dynamics_smoothing(float(req["smoothing"]))
    mus.set_ignore_tendon_compliance(True)
    mus.addNewPathPoint("o", model.getGround(), osim.Vec3(0))
    mus.addNewPathPoint("i", body, osim.Vec3(0.2, 0, 0))
    model.addForce(mus)
    state = model.initSystem()
    rates = []
    for a, e in req["activation_excitation"]:
        mus.setActivation(state, float(a))
        model.realizeVelocity(state)
        controls = model.getControls(state)
        controls.set(0, float(e))
        model.setControls(state, controls)
        model.realizeAcceleration(state)
        rates.append(mus.getStateVariableDerivativeValue(state, "activation"))
    out["activation_rate"] = rates
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print("usage: python -m slipocp.checks.opensim_worker REQUEST.json RESPONSE.json", file=sys.stderr)
        return 2
    with open(argv[0]) as fh:
        req = json.load(fh)
    _log_beside(os.path.dirname(os.path.abspath(argv[1])))
    job = {"facts": facts, "inverse_dynamics": inverse_dynamics, "id_tool": id_tool, "muscle_paths": muscle_paths,
           "simm_spline": simm_spline, "degroote_curves": degroote_curves}[req["kind"]]
    result = job(req)
    with open(argv[1], "w") as fh:
        json.dump(result, fh)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
