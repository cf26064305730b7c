"""The JSON value types of report.json and the Rerun report entity."""

from __future__ import annotations

from typing import TypeAlias

Json: TypeAlias = "str | int | float | bool | list[Json] | dict[str, Json] | None"
"""A JSON value (after :func:`trajsig.pipeline.outputs.json_safe`)."""

JsonDict: TypeAlias = "dict[str, Json]"
"""A JSON object: a report section."""
