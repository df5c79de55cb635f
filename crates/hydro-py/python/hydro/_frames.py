"""pandas conversion of :class:`hydro.SimulationResult` (the ``pandas`` extra)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hydro._hydro import SimulationResult


def to_pandas(result: SimulationResult) -> Any:
    """The recording as a DataFrame with the columns of ``hydro run``'s CSV.

    Args:
        result: a simulation result.

    Returns:
        pandas.DataFrame: indexed by ``t`` (s), one column per signal and
        joint (``q_1``, ``q_2``, ..., ``z3_n``), float64 (copies: the frame
        is writable, the result's arrays are not); the unit of each column
        and of the index in ``df.attrs["units"]`` (``{"t": "s", "q_1":
        "rad", ...}``, :attr:`SimulationResult.units`).

    Raises:
        ImportError: pandas is not installed (``pip install 'hydro-rise[pandas]'``).
    """
    try:
        import pandas as pd  # type: ignore[import-untyped, unused-ignore]
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "SimulationResult.to_pandas needs pandas: pip install 'hydro-rise[pandas]'"
        ) from e
    from hydro._hydro import SIGNALS

    columns = {}
    for name in SIGNALS:
        if name == "t":
            continue  # the index
        values = result.signal(name)
        if values.ndim == 1:
            columns[name] = values.copy()
            continue
        for j in range(result.n_joints):
            columns[f"{name}_{j + 1}"] = values[:, j].copy()
    frame = pd.DataFrame(columns, index=pd.Index(result.t.copy(), name="t"))
    frame.attrs["units"] = dict(result.units)
    return frame
