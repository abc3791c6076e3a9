"""Parquet files of a LeRobot dataset, with pyarrow only (no pandas, no ``datasets``).

Vectors are stored as fixed-size lists (what ``datasets.Sequence(length=n)`` reads), scalars of
shape (1,) as plain columns (``datasets.Value``). ``meta/tasks.parquet`` carries the pandas
metadata that makes ``pandas.read_parquet`` return LeRobot's frame (index "task", column
``task_index``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from motif_rl.io import atomic_output
from motif_rl.lerobot.schema import LeRobotFormatError

_ARROW = {"float32": pa.float32(), "float64": pa.float64(), "int64": pa.int64(), "bool": pa.bool_()}
_NUMPY = {"float32": np.float32, "float64": np.float64, "int64": np.int64, "bool": np.bool_}


def column(values: np.ndarray, dtype: str) -> pa.Array:
    """(N,) or (N, 1) values -> a scalar column, (N, D) -> a fixed-size list column."""
    values = np.asarray(values)
    typ = _ARROW[dtype]
    flat = pa.array(values.reshape(-1).astype(_NUMPY[dtype]), type=typ)
    if values.ndim == 1 or (values.ndim == 2 and values.shape[1] == 1):
        return flat
    return pa.FixedSizeListArray.from_arrays(flat, values.shape[1])


def write_table(path: Path, columns: dict[str, pa.Array], metadata: dict | None = None) -> None:
    """Write one parquet file atomically."""
    table = pa.table(columns)
    if metadata:
        table = table.replace_schema_metadata(metadata)
    with atomic_output(path, suffix=".parquet") as tmp:
        pq.write_table(table, tmp)


def write_tasks(path: Path, tasks: list[str]) -> None:
    """``meta/tasks.parquet``: task strings (the pandas index "task") and their ``task_index``."""
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {
                "name": "task",
                "field_name": "task",
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": None,
            },
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }
    write_table(
        path,
        {
            "task_index": pa.array(range(len(tasks)), type=pa.int64()),
            "task": pa.array(tasks, type=pa.string()),
        },
        {b"pandas": json.dumps(pandas_meta).encode()},
    )


def read_table(path: Path) -> pa.Table:
    """One parquet file; LeRobotFormatError naming it when unreadable."""
    try:
        return pq.read_table(path)
    except (OSError, pa.ArrowException) as err:
        raise LeRobotFormatError(f"{path}: cannot read the parquet file ({err})") from None


def read_tables(root: Path, folder: str) -> pa.Table:
    """All ``<folder>/chunk-*/file-*.parquet`` of a dataset, in order, as one table."""
    paths = sorted((root / folder).glob("*/*.parquet"))
    if not paths:
        raise LeRobotFormatError(
            f"{root / folder} holds no chunk-*/file-*.parquet files: the dataset is incomplete "
            "(a LeRobot v3.0 dataset has meta/episodes/ and data/ parquet chunks)"
        )
    tables = [read_table(p) for p in paths]
    try:
        return pa.concat_tables(tables, promote_options="default")
    except pa.ArrowInvalid as err:
        raise LeRobotFormatError(
            f"{root / folder}: its files have different columns ({err})"
        ) from None


def read_tasks(root: Path) -> dict[int, str]:
    """``{task_index: task string}`` from ``meta/tasks.parquet``."""
    path = root / "meta" / "tasks.parquet"
    if not path.exists():
        raise LeRobotFormatError(f"{path} is missing: a LeRobot v3.0 dataset lists its tasks there")
    table = read_table(path)
    names = table.column_names
    text = next((c for c in ("task", "__index_level_0__") if c in names), None)
    if text is None or "task_index" not in names:
        raise LeRobotFormatError(
            f"{path}: expected the task strings (index 'task') and a 'task_index' column, got "
            f"columns {names}"
        )
    return dict(zip(table.column("task_index").to_pylist(), table.column(text).to_pylist()))


def as_array(table: pa.Table, name: str) -> np.ndarray:
    """A column as a numpy array: (N,) for scalars, (N, D) for fixed-size or regular lists."""
    col = table.column(name).combine_chunks()
    if pa.types.is_fixed_size_list(col.type):
        return col.flatten().to_numpy(zero_copy_only=False).reshape(len(col), col.type.list_size)
    if pa.types.is_list(col.type) or pa.types.is_large_list(col.type):
        rows = col.to_pylist()
        return np.asarray(rows)
    return col.to_numpy(zero_copy_only=False)
