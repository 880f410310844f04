r"""Parameter studies: σ, :math:`M_0` and the dynamic factor for many cases at once.

A *case* is the scenario with some fields replaced: the running ``speed`` [m/s]
and any numeric field of the parameter classes, named ``section.field``
(``"track.stiffness"``, ``"adhesion.creep_slope"``, ``"drive.motor_torque_slope"``,
``"vehicle.sprung_mass"``, ``"adhesion.adhesion_coefficient"``, …; see
:func:`study_fields`). :func:`evaluate` takes arrays of such values (one entry per
case), :func:`sweep` the Cartesian product of value lists, which it generates chunk
by chunk (:class:`CaseGrid`), locally or on a Dask cluster.

No python-control object is built per case. The cascade
w → track filter → vertical model → drive is lower block-triangular, so each output
is a product of block transfer functions,

.. math::

    \frac{y}{w}(s) = v^{-1/2}\,\frac{b_1(s/v)}{a_1(s/v)}
        \cdot \frac{N_{T}(s)}{\Delta_v(s)} \cdot \frac{N_{y}(s)}{\Delta_d(s)},

with the speed entering only the track filter (:math:`b_1/a_1` is the filter at
1 m/s). The block polynomials come from the mechanical matrices of all cases at once
(:mod:`railstoch._batched`), and the variance is the H2 integral of the product,
evaluated by Åström's Routh-table recursion, which also decides stability. The
derivation, the scaling of the Laplace variable and the accuracy are in
``docs/studies.md``. Every fast result carries an error estimate (column
``error_estimate``): the change of σ when every block-polynomial coefficient is moved
by its rounding bound (the same cofactor expansion on absolute values). Cases whose
estimate exceeds :data:`FAST_RTOL` are solved again by the exact per-case route
(:func:`railstoch.covariance` on :func:`railstoch.track_vehicle_system`); the
``route`` column says which one was used.

Unstable cases are not errors here: their σ and d are NaN, ``stable`` is False,
``status`` is ``"unstable"``. ``max_real_eigenvalue`` [1/s] is the largest real part
of the eigenvalues of the interconnected system: >= 0 for unstable cases; for stable
ones (by default in :func:`sweep`, with ``margins=True`` in :func:`evaluate`) its
distance from 0 is the stability margin (the decay rate of the slowest mode).
"""

from __future__ import annotations

import warnings

from ._bogie_study import BogieEngine
from ._errors import ParameterError
from ._output import ProgressBar
from ._study_engine import _evaluate_arrays, engine_for, evaluate_chunk
from ._study_fields import (OUTPUT_UNITS, _as_cases, _warn, case_scenario, study_fields, study_warnings,
                            unloading_count, unloading_text)
from ._study_fields import _unknown_field  # noqa: F401 (the command line's sweep names an unknown field with it)
from ._study_grid import CaseGrid, make_grid
from ._study_result import CsvSink, StudyResult
from ._validate import count, guarded, instance, names_argument, scenario_argument
from ._warnings import UnloadingWarning
from .distributed import sweep_distributed
from .loads import level
from .scenario import Scenario

__all__ = [
    "OUTPUT_UNITS",
    "CaseGrid",
    "CsvSink",
    "StudyResult",
    "case_scenario",
    "evaluate",
    "evaluate_chunk",
    "make_grid",
    "study_fields",
    "sweep",
]


def evaluate(scenario, cases, *, outputs=("M",), k=3.0, derivative_outputs=(), margins=False, vertical=None,
             drive=None):
    """σ of named outputs, :math:`M_0` and the dynamic factor for arrays of cases.

    Parameters
    ----------
    scenario : Scenario
        The base case; every field not in ``cases`` keeps its value. A scenario with a
        ``[bogie]`` section is evaluated on the bogie's batched route (exact wheelbase
        delays), its fields ``bogie.wheelset_spacing`` … varied like the others and each
        output reported per wheelset (``sigma_M_1``, ``sigma_M_2``, …; ``docs/studies.md``,
        "Bogie scenarios").
    cases : mapping
        ``{field: values}``: ``"speed"`` [m/s] is required, other fields as in
        :func:`study_fields`; arrays of one common length N (scalars broadcast).
    outputs : sequence of str
        Outputs whose standard deviation is reported as ``sigma_<name>`` (see
        :data:`OUTPUT_UNITS`); ``inf`` where the output has a white-noise component.
        ``sigma_M`` is always reported (it gives the dynamic factor).
    k : float
        Level of the dynamic factor in standard deviations [-], >= 0.
    derivative_outputs : sequence of str
        Outputs whose time derivative's σ is also reported, as ``sigma_rate_<name>``
        [unit/s] (``inf`` where not finite).
    margins : bool
        Give ``max_real_eigenvalue`` [1/s] for the stable cases too (their stability
        margin); by default it is NaN there. The eigenvalues are computed once per
        distinct vertical and drive model, so a grid (many speeds per parameter set)
        costs almost nothing extra, but on arrays of all-distinct parameter sets
        they take 5–10 times the rest of the evaluation: off by default here, on by
        default in :func:`sweep`.
    vertical, drive : BlockModel or control.StateSpace, optional
        A user's block in place of the built-in vertical model or drive, run on the
        same batched engine: a :class:`~railstoch.BlockModel` (its matrices as a
        function of its parameters, which become the fields ``"drive.<name>"`` /
        ``"vertical.<name>"`` of ``cases``) or a fixed :class:`control.StateSpace`.
        Its inputs must be signals of the block before it (the drive's: outputs of the
        vertical model, ``T`` [N]; the vertical block's: ``u``, ``du``, ``ddu`` of the
        track filter) and the drive must produce ``M`` [N m]. Any number of
        coordinates (states); cases the fast route cannot serve are solved per case by
        :func:`railstoch.covariance` on :func:`railstoch.track_vehicle_system` with the
        case's block (``route`` is ``"lyapunov"``). For a bogie scenario the drive block is
        every wheelset's (its cases solved per case by :func:`railstoch.bogie_system`), and
        a ``vertical`` block is refused: the bogie's vertical model is its own.

    Returns
    -------
    StudyResult
        Columns in the order: case fields, σ columns, ``mean_shaft_torque`` [N m],
        ``dynamic_factor`` [-], ``stable``, ``max_real_eigenvalue`` [1/s], ``status``,
        ``route``, ``error_estimate`` [-].

    Raises
    ------
    ParameterError
        For an unknown field or an invalid value (naming the field and its unit).
    SignalError
        For an unknown output.

    Examples
    --------
    >>> import numpy as np
    >>> from railstoch import default_scenario
    >>> sc = default_scenario()
    >>> res = evaluate(sc, {"speed": 20.0, "drive.motor_torque_slope": [-2000.0, 5e4]})
    >>> res["status"].tolist()
    ['ok', 'unstable']
    >>> bool(res["max_real_eigenvalue"][1] > 0), bool(np.isnan(res["sigma_M"][1]))
    (True, True)

    A user's fixed drive block (here the built-in one as a ``StateSpace``) gives the same σ:

    >>> from railstoch import drive_model
    >>> fixed = drive_model(sc.drive, sc.adhesion, sc.vehicle.wheel_radius)
    >>> a = evaluate(sc, {"speed": [10.0, 30.0]}, drive=fixed)
    >>> b = evaluate(sc, {"speed": [10.0, 30.0]})
    >>> bool(np.allclose(a["sigma_M"], b["sigma_M"], rtol=1e-9, atol=0))
    True

    A bogie of two wheelsets, its wheelset spacing varied:

    >>> from railstoch import Bogie
    >>> bo = sc.replace(bogie=Bogie(2, 2.6, 3000.0, 2500.0, 1.2e6, 3.0e4))
    >>> res = evaluate(bo, {"speed": 20.0, "bogie.wheelset_spacing": [1.8, 2.6]})
    >>> res["route"].tolist(), res.units["sigma_M_2"]
    (['batched', 'batched'], 'N m')
    """
    arrays = _as_cases(scenario_argument(scenario), cases, vertical=vertical, drive=drive)
    k = level(k)
    outputs = tuple(dict.fromkeys(("M",) + tuple(names_argument("outputs", outputs))))
    engine = _engine(scenario, outputs, tuple(names_argument("derivative_outputs", derivative_outputs)),
                     vertical=vertical, drive=drive)
    _warn(study_warnings(scenario, arrays))
    result = _run(engine, arrays, k, margins)
    count = unloading_count(result)
    if count:
        warnings.warn(unloading_text(count, len(result)), UnloadingWarning, stacklevel=2)
    return result


def _engine(scenario, outputs, derivative_outputs, *, vertical=None, drive=None):
    """The study engine of the scenario's model: the bogie's for a scenario with ``[bogie]``."""
    if getattr(scenario, "bogie", None) is not None:
        return BogieEngine(scenario, outputs, derivative_outputs, vertical=vertical, drive=drive)
    return engine_for(scenario, outputs, derivative_outputs, vertical=vertical, drive=drive)


def _run(engine, arrays, k, margins):
    if isinstance(engine, BogieEngine):
        return engine.evaluate(arrays, k, margins)
    return _evaluate_arrays(engine, arrays, k, margins)


#: Default largest sweep [cases]: 10⁷ cases are about 1 GB of CSV and, on one core, an
#: hour of computation; :func:`sweep` refuses more unless ``max_cases`` is raised.
MAX_CASES = 10_000_000


@guarded("the sweep")
def sweep(scenario, speeds=None, vary=None, *, outputs=("M",), k=3.0, chunk_size=100_000,
          progress=False, scheduler=None, sink=None, max_cases=MAX_CASES, margins=True, vertical=None,
          drive=None):
    """Evaluate the Cartesian product of speeds and varied fields.

    Parameters
    ----------
    scenario : Scenario
    speeds : array_like, optional
        Running speeds [m/s]; the scenario's own by default.
    vary : mapping, optional
        ``{field: values}``, fields as in :func:`study_fields`; the cases are the
        product of ``speeds`` and all value lists.
    outputs, k
        As for :func:`evaluate`.
    chunk_size : int
        Cases per batch [-]; bounds the memory (about 2 kB per case while it is
        evaluated).
    progress : bool or None
        Show a progress bar on stderr; ``None``: only if stderr is a terminal.
    scheduler : None, "local", str or distributed.Client
        ``None`` runs in this process; otherwise the chunks run on Dask
        (:func:`railstoch.distributed.sweep_distributed`): ``"local"`` starts an
        embedded ``LocalCluster``, a string is a scheduler address, or a ``Client``.
        A bogie scenario's chunks run on the bogie's route there, as in this process.
    sink : callable, optional
        Called with each chunk's :class:`StudyResult`, in order; nothing is kept and
        ``None`` is returned (for studies too large to hold in memory).
    max_cases : int
        Largest number of cases accepted [-], :data:`MAX_CASES` by default; a larger
        product is refused before anything is computed. Raise it deliberately.
    margins : bool
        As for :func:`evaluate`, but on by default: a grid repeats each vertical and
        drive model for every speed, so the stability margins cost little (always
        on with a ``scheduler``).
    vertical, drive : BlockModel or control.StateSpace, optional
        A user's block, as for :func:`evaluate`; the parameters of a
        :class:`~railstoch.BlockModel` vary through ``vary`` as ``"drive.<name>"``
        (``"vertical.<name>"``). With a ``scheduler`` the block is sent to the workers,
        so its matrices function must be importable there (defined in a module).

    Returns
    -------
    StudyResult or None
        Rows in the grid order, ``speed`` varying fastest; ``None`` with a ``sink``.

    Examples
    --------
    >>> from railstoch import default_scenario
    >>> res = sweep(default_scenario(), [10.0, 20.0], {"adhesion.creep_slope": [1.0, 2.0]})
    >>> res["adhesion.creep_slope"].tolist(), res["speed"].tolist()
    ([1.0, 1.0, 2.0, 2.0], [10.0, 20.0, 10.0, 20.0])

    A user's drive as a function of its parameters (here the built-in equations,
    :func:`railstoch.drive.drive_matrices`), its shaft stiffness ``s_c`` varied:

    >>> from railstoch import BlockModel
    >>> from railstoch.drive import drive_matrices
    >>> block = BlockModel(drive_matrices, {
    ...     "th": 450.0, "thk": 250.0, "s_c": 3e6, "kc": 500.0, "gamma": -2000.0,
    ...     "mu0": "adhesion.adhesion_coefficient", "t0": "adhesion.static_wheel_load",
    ...     "beta": "adhesion.creep_slope", "r": "vehicle.wheel_radius"},
    ...     units={"th": "kg m²", "thk": "kg m²", "s_c": "N m/rad", "kc": "N m s/rad", "gamma": "N m s/rad"},
    ...     name="drive")
    >>> res = sweep(default_scenario(), [10.0, 20.0], {"drive.s_c": [2e6, 4e6]}, drive=block)
    >>> res["drive.s_c"].tolist(), res.units["drive.s_c"], res["route"].tolist()
    ([2000000.0, 2000000.0, 4000000.0, 4000000.0], 'N m/rad', ['batched', 'batched', 'batched', 'batched'])
    """
    instance("scenario", scenario, Scenario, "a railstoch Scenario (load_scenario, default_scenario)")
    count("chunk_size", chunk_size, unit="cases")
    k = level(k)
    limit = count("max_cases", max_cases, unit="cases")
    grid = make_grid(scenario, speeds, vary, vertical=vertical, drive=drive)
    if len(grid) > limit:
        raise ParameterError(
            f"the sweep has {len(grid):.4g} cases (speeds × varied values), more than `max_cases` = {limit}; "
            "narrow the ranges, or raise `max_cases` if you mean it"
        )
    _warn(study_warnings(scenario, dict(grid.axes)))
    if scheduler is not None:
        if scenario.bogie is not None:  # a bad output or block is refused here, before any task is sent
            _engine(scenario, tuple(dict.fromkeys(("M",) + tuple(names_argument("outputs", outputs)))), (),
                    vertical=vertical, drive=drive)
        return sweep_distributed(grid, outputs=outputs, k=k, chunk_size=chunk_size, scheduler=scheduler,
                                 progress=progress, sink=sink)
    engine = _engine(scenario, tuple(dict.fromkeys(("M",) + tuple(names_argument("outputs", outputs)))), (),
                     vertical=vertical, drive=drive)
    bar = ProgressBar(len(grid), "cases", enabled=None if progress is None else bool(progress))
    parts = []
    unloading = 0
    try:
        for start, stop in grid.chunks(chunk_size):
            part = _run(engine, grid.cases(start, stop), k, margins)
            unloading += unloading_count(part)
            if sink is None:
                parts.append(part)
            else:
                sink(part)
            bar.update(stop - start)
    finally:
        bar.close()
    if unloading:
        warnings.warn(unloading_text(unloading, len(grid)), UnloadingWarning, stacklevel=2)
    return StudyResult.concatenate(parts) if sink is None else None

