"""The kinds of ``planner/events`` messages: JSON objects, one per event (docs/interfaces.md).

``local_minimum``: the Verlet heuristic predicted a local minimum and neglected obstacles
(the paper's Fig. 3 record). ``fallback``: the navigation function took over a plan from
where the heuristic was trapped. Events recorded before ``kind`` existed are local minima.
"""

from __future__ import annotations

from typing import Any

LOCAL_MINIMUM = 'local_minimum'
FALLBACK = 'fallback'


def event_kind(event: dict[str, Any]) -> str:
    """The event's ``kind`` (``local_minimum`` when it has none)."""
    kind = event.get('kind', LOCAL_MINIMUM)
    return kind if isinstance(kind, str) else LOCAL_MINIMUM
