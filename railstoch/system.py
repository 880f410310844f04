r"""Interconnection of the track filter, the vertical model and the drive by signal names.

The signal contract (see ``docs/concepts.md``):

==========  ===========================================  =======================  ==========
signal      meaning                                      produced by              unit
==========  ===========================================  =======================  ==========
``w``       unit-intensity white noise                   external input           [√s]·…
``u``       rail unevenness under the wheel              track filter             [m]
``du``      its time derivative                          track filter             [m/s]
``ddu``     its second derivative                        track filter             [m/s²]
``T``       wheelset–rail force fluctuation T̃            vertical model           [N]
            (both wheels together)
``M``       elastic shaft-torque fluctuation M̃           drive model              [N m]
==========  ===========================================  =======================  ==========

Any :class:`control.StateSpace` whose inputs are among the signals produced by the
other blocks can replace the vertical or the drive model: a three-inertia drive with
a gear stage needs only the input ``T`` and an output ``M``.
"""

from __future__ import annotations

import control as ct
import numpy as np

from ._errors import SignalError, StabilityError
from .adhesion import law_name, linearisation
from ._validate import names_argument, scenario_argument, shown
from .covariance import check_stability
from .drive import drive_model
from .parameters import check_speed
from .quantities import SIGNAL_UNITS
from .vertical import vertical_model

__all__ = ["connect_blocks", "explain_instability", "track_vehicle_system"]


def connect_blocks(blocks, *, outputs=None, noise_inputs=("w",), name="track_vehicle"):
    """Interconnect state-space blocks whose signals share names.

    Parameters
    ----------
    blocks : sequence of control.StateSpace
        The blocks; every input must be an output of exactly one block or a declared
        noise input.
    outputs : sequence of str, optional
        External outputs; by default every output of every block.
    noise_inputs : sequence of str
        The external white-noise inputs, ``w`` (the track's) by default. Each is
        consumed by exactly one block: a second block with an input of the same name
        is an error, never silently driven by the same noise. A user's extra source
        (a motor-torque ripple ``w_motor``) is declared here and given its intensity
        in :func:`~railstoch.covariance`.
    name : str
        Name of the interconnected system.

    Returns
    -------
    control.StateSpace
        One system with the noise inputs and the named outputs; its states are the
        blocks' states prefixed with the block names.

    Raises
    ------
    SignalError
        If two blocks produce the same signal, an input is produced by no block,
        two blocks consume one noise input, or a requested output does not exist.

    Examples
    --------
    The three blocks of :func:`track_vehicle_system`, connected by their signal names:

    >>> from railstoch import default_scenario, drive_model, vertical_model
    >>> sc = default_scenario()
    >>> blocks = [sc.irregularity.shaping_filter(20.0),
    ...           vertical_model(sc.vehicle, sc.track),
    ...           drive_model(sc.drive, sc.adhesion, sc.vehicle.wheel_radius)]
    >>> sys = connect_blocks(blocks, outputs=["T", "M"])
    >>> sys.input_labels, sys.output_labels, sys.nstates
    (['w'], ['T', 'M'], 9)
    """
    if isinstance(blocks, (str, bytes)) or not isinstance(blocks, (list, tuple)):
        raise SignalError(f"`blocks` must be a list of control.StateSpace, got {shown(blocks)}")
    blocks = list(blocks)
    producers = {}
    for block in blocks:
        if not isinstance(block, ct.StateSpace):
            raise SignalError(f"block {getattr(block, 'name', block)!r} must be a control.StateSpace")
        if not block.isctime():
            raise SignalError(f"block {block.name!r} must be continuous-time")
        for label in block.output_labels:
            if label in producers:
                raise SignalError(
                    f"signal {label!r} is produced by both {producers[label]!r} and {block.name!r}"
                )
            producers[label] = block.name
    names = [b.name for b in blocks]
    if len(set(names)) != len(names):
        raise SignalError(f"block names must be unique (they prefix the states), got {names}")
    noise_inputs = list(noise_inputs)
    consumers = {}
    for block in blocks:
        for label in block.input_labels:
            if label in noise_inputs:
                if label in consumers:
                    raise SignalError(
                        f"noise input {label!r} is consumed by both {consumers[label]!r} and {block.name!r}: "
                        "one white noise would drive both; give the second its own name and declare it "
                        "in `noise_inputs` (or use `delays` in covariance() for one source seen twice)"
                    )
                consumers[label] = block.name
            if label in producers and label in noise_inputs:
                raise SignalError(f"signal {label!r} is both a noise input and an output of {producers[label]!r}")
            if label not in noise_inputs and label not in producers:
                hint = ""
                if label == "ddu":
                    hint = (" (the rail acceleration is not a finite signal for a spectrum falling only as"
                            " Ω⁻²; use a Hertz contact, `contact_stiffness` [N/m])")
                raise SignalError(
                    f"input {label!r} of block {block.name!r} is produced by no block{hint}; "
                    f"available signals: {', '.join(noise_inputs + list(producers))} "
                    "(declare a further white-noise input in `noise_inputs`)"
                )
    external = list(producers) if outputs is None else names_argument("outputs", outputs)
    for label in external:
        if label not in producers:
            raise SignalError(f"no block produces the requested output {label!r}; available: {', '.join(producers)}")
    consumed = {label for b in blocks for label in b.input_labels}
    unused = [label for label in producers if label not in consumed and label not in external]
    missing = [label for label in noise_inputs if label not in consumers]
    if missing:
        raise SignalError(f"noise input {missing[0]!r} is consumed by no block")
    return ct.interconnect(
        blocks,
        inplist=noise_inputs,
        outlist=external,
        inputs=noise_inputs,
        outputs=external,
        ignore_outputs=unused or None,
        name=name,
    )


def track_vehicle_system(scenario, speed, *, vertical=None, drive=None, outputs=None, noise_inputs=()):
    """The complete model w → track filter → vertical → drive of a scenario at one speed.

    Parameters
    ----------
    scenario : Scenario
        Vehicle, track, irregularity, drive and adhesion data.
    speed : float
        Running speed :math:`v` [m/s].
    vertical, drive : control.StateSpace, optional
        Replacement blocks honouring the signal contract; by default the models of
        :mod:`railstoch.vertical` and :mod:`railstoch.drive` built from ``scenario``.
    outputs : sequence of str, optional
        External outputs; all signals by default.
    noise_inputs : sequence of str
        Further white-noise inputs of the replacement blocks, besides the track's
        ``w``; they become inputs of the system (see :func:`connect_blocks`).

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> sys = track_vehicle_system(default_scenario(), 20.0)
    >>> sys.input_labels, sys.nstates
    (['w'], 9)
    """
    scenario_argument(scenario)
    speed = check_speed("speed", speed)
    track, vertical, drive, built_in_vertical = _blocks(scenario, speed, vertical, drive)
    system = connect_blocks([track, vertical, drive], outputs=outputs, noise_inputs=("w", *noise_inputs))
    if built_in_vertical:
        system = _relative_to_profile(system, track, ("vertical_z", "vertical_z_k"))
    return system


def _blocks(scenario, speed, vertical, drive):
    track = scenario.irregularity.shaping_filter(speed, name="track")
    built_in_vertical = vertical is None
    if built_in_vertical:
        vertical = vertical_model(scenario.vehicle, scenario.track)
    if drive is None:
        drive = drive_model(scenario.drive, scenario.adhesion, scenario.vehicle.wheel_radius, speed=speed)
    for block, role, signal in ((vertical, "vertical", "T"), (drive, "drive", "M")):
        if isinstance(block, ct.StateSpace) and signal not in block.output_labels:
            raise SignalError(
                f"the {role} model {block.name!r} must produce the output {signal!r} [{SIGNAL_UNITS[signal]}]; "
                f"its outputs are {', '.join(block.output_labels)}"
            )
    return track, vertical, drive, built_in_vertical


def explain_instability(scenario, speed, *, vertical=None, drive=None):
    """Why the system of a scenario has no stationary state: the unstable block, in words.

    The interconnection is a cascade (track → vertical → drive) without feedback, so it
    is asymptotically stable exactly when every block is; this names the block that is
    not, with its eigenvalues [1/s] and, for the built-in drive, the parameters that
    decide its stability.

    Returns
    -------
    str or None
        A one-line explanation, or ``None`` if every block is asymptotically stable.

    Examples
    --------
    >>> from railstoch import Drive, default_scenario
    >>> sc = default_scenario()
    >>> explain_instability(sc, 20.0) is None
    True
    >>> rising = sc.replace(drive=Drive(450.0, 250.0, 3e6, 500.0, 9000.0))
    >>> print(explain_instability(rising, 20.0))  # doctest: +ELLIPSIS
    scenario <default> at 20 [m/s]: the drive model is unstable, eigenvalue(s) 0.6432 ± 80.4j [1/s]; ...
    """
    scenario_argument(scenario)
    speed = check_speed("speed", speed)
    built_in_drive = drive is None
    track, vertical, drive, _ = _blocks(scenario, speed, vertical, drive)
    for block, role in ((track, "track filter"), (vertical, "vertical model"), (drive, "drive model")):
        try:
            check_stability(block)
        except StabilityError as exc:
            detail = str(exc).split("eigenvalue(s) ", 1)[-1].split(" [1/s]", 1)[0]
            kind = "marginally stable" if "marginally" in str(exc) else "unstable"
            hint = ""
            if role == "drive model" and built_in_drive:
                d, a = scenario.drive, scenario.adhesion
                if law_name(a) == "constant":
                    creep = "T0 β r²", f"`creep_slope` β = {a.creep_slope:g} [s/m]"
                else:  # the law's slope at its operating point stands for T0 β
                    slope = float(linearisation(a, speed)[0])
                    creep = ("(∂F/∂w) r²", f"the {law_name(a)} law's slope ∂F/∂w = {slope:.4g} [N s/m] at its "
                                           "operating point")
                hint = (
                    f"; the drive is damped by k_c - γ on the motor side and {creep[0]} on the wheelset: "
                    f"`motor_torque_slope` γ = {d.motor_torque_slope:g} [N m s/rad] (> 0 is a rising, "
                    f"destabilising characteristic), `shaft_damping` k_c = {d.shaft_damping:g} [N m s/rad], "
                    f"{creep[1]}"
                )
            return (f"scenario {scenario.source} at {speed:g} [m/s]: the {role} is {kind}, "
                    f"eigenvalue(s) {detail} [1/s]{hint}")
    return None


def _relative_to_profile(system, track, states):
    r"""Measure the displacements that follow the profile relative to it.

    At long wavelengths the sprung mass and the wheelset ride on the profile,
    :math:`z \approx z_k \approx u`, while the forces depend on the small
    differences (suspension deflection, contact compression). In absolute
    coordinates the covariance of such a difference is the difference of nearly
    equal covariances, and up to half the digits are lost at low speed with Hertz
    contact. The similarity transform :math:`\tilde x_i = x_i - u` (``u`` a strictly
    proper output of the track filter) changes neither the transfer functions nor
    the outputs, and makes every output an exact combination of small states; the
    states are renamed ``vertical_z-u`` and ``vertical_z_k-u``.
    """
    u_row = np.zeros(system.nstates)
    track_states = [f"{track.name}_{label}" for label in track.state_labels]
    columns = [system.state_labels.index(label) for label in track_states]
    u_row[columns] = np.asarray(track.C)[track.output_labels.index("u")]
    transform = np.eye(system.nstates)
    inverse = np.eye(system.nstates)  # exact: u depends on track states only, which stay
    labels = list(system.state_labels)
    for name in states:
        i = labels.index(name)
        transform[i] -= u_row
        inverse[i] += u_row
        labels[i] = f"{name}-u"
    return ct.ss(
        transform @ system.A @ inverse,
        transform @ system.B,
        system.C @ inverse,
        system.D,
        inputs=system.input_labels,
        outputs=system.output_labels,
        states=labels,
        name=system.name,
    )
