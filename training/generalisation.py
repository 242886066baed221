"""Per-policy verdicts of the bench: one policy on every field, and the field families it never saw.

The bench's targets (:func:`.bench.targets`) take, per field, the best of all learned policies, so
that a different specialist may answer each field. Two questions are about one policy at a time:

* **all-round** (:func:`allround`): does a single learned policy, as deployed (an ``agent:`` row
  is the policy as shipped, a ``memshield:`` row the same policy through the memory shield), meet
  the target rule (:func:`meets`) on every field of its dimension?
* **held out** (:func:`held_out`): on the fields whose family (the field generator, ``forest``,
  ``wall``, ``crossing``...) appears nowhere in a policy's training fields (:func:`trained_families`:
  its field, or every spec of its field mix), how does it score beside the laws?

A field's family is its generator's name (:func:`family`): a forest with random walkers is a
forest, the open field of the four-vehicle swap is ``empty``. A density curriculum stays in its family.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping, Optional, Sequence

from radar_avoid_gym.envs.setup import DEFAULT_FIELDS

from .fieldmix import FIELD_MIXES

#: success needed above the best law where that law succeeds less than :data:`HIGH_SUCCESS`
MARGIN = 0.10
#: the best law's success from which a learned policy need only match it
HIGH_SUCCESS = 0.9


def meets(row: Mapping[str, Any], law: Mapping[str, Any]) -> tuple[bool, float]:
    """The target rule for one learned row against the best law's row: ``(met, needed success margin)``.

    Where the law succeeds < 90 %, the learned row must succeed >= 10 points more; elsewhere not
    less; in both cases with a collision rate not above the law's. A row with 0 % success never meets it.
    """
    need = MARGIN if law["success"] < HIGH_SUCCESS else 0.0
    met = (
        row["success"] > 0.0
        and row["success"] >= law["success"] + need - 1e-12
        and row["collision"] <= law["collision"] + 1e-12
    )
    return bool(met), need


def rank(s: Mapping[str, Any]) -> tuple:
    """The order of "best": highest success, then fewest collisions."""
    return (s["success"], -s["collision"])


def best_laws(summary: Sequence[Mapping[str, Any]]) -> dict[str, Mapping[str, Any]]:
    """Field -> the best law row at any of its settings (highest success, then fewest collisions)."""
    out: dict[str, Mapping[str, Any]] = {}
    for s in summary:
        if s["policy"].startswith("law:") and not s["policy"].endswith("@best"):
            if s["field"] not in out or rank(s) > rank(out[s["field"]]):
                out[s["field"]] = s
    return out


def learned_rows(summary: Sequence[Mapping[str, Any]]) -> dict[str, list[Mapping[str, Any]]]:
    """Learned policy name -> its rows, in the summary's field order (laws and ``@best`` copies left out)."""
    out: dict[str, list[Mapping[str, Any]]] = {}
    for s in summary:
        if not s["policy"].startswith("law:") and not s["policy"].endswith("@best"):
            out.setdefault(s["policy"], []).append(s)
    return out


def allround(summary: Sequence[Mapping[str, Any]]) -> list[dict]:
    """Every learned policy against the best law on each field it flew: fields met, and the misses.

    Rows, most fields met first: ``policy``, ``fields`` (flown), ``met`` (count), ``missed`` (a list
    of ``{"field", "gap_points", "needed_points", "collision", "law_collision"}``).
    """
    laws = best_laws(summary)
    out: list[dict[str, Any]] = []
    for policy, rows in learned_rows(summary).items():
        missed = []
        judged = [r for r in rows if r["field"] in laws]
        for r in judged:
            law = laws[r["field"]]
            ok, need = meets(r, law)
            if not ok:
                missed.append(
                    {
                        "field": r["field"],
                        "gap_points": 100 * (r["success"] - law["success"]),
                        "needed_points": 100 * need,
                        "collision": r["collision"],
                        "law_collision": law["collision"],
                    }
                )
        out.append({"policy": policy, "fields": len(judged), "met": len(judged) - len(missed), "missed": missed})
    out.sort(key=lambda a: (-(int(a["met"]) / max(int(a["fields"]), 1)), str(a["policy"])))
    return out


def family(env_kwargs: Mapping[str, Any], dim: int) -> str:
    """A field's family: its generator's name (the env's default field where the kwargs name none)."""
    name = env_kwargs.get("field")
    return name if isinstance(name, str) else DEFAULT_FIELDS[dim]


def trained_families(meta: Mapping[str, Any]) -> frozenset[str]:
    """The field families of a training record (an agent's json or a run's ``train_meta.json``).

    With a field mix: the generator of every spec of every stage; else the family of its env kwargs.

    :raises ValueError: no ``dim``/``env_id`` to tell the dimension by, env kwargs that are not an
        object, or an unknown field mix.
    """
    kwargs = meta.get("env_kwargs") or {}
    if not isinstance(kwargs, Mapping):
        raise ValueError(f"training record: env_kwargs must be an object, got {kwargs!r:.80}")
    mix = kwargs.get("field_mix")
    if mix is not None:
        if not isinstance(mix, str) or mix not in FIELD_MIXES:
            raise ValueError(f"training record: unknown field_mix {mix!r}; known: {', '.join(FIELD_MIXES)}")
        return frozenset(spec["field"] for stage in FIELD_MIXES[mix] for spec in stage)
    return frozenset({family(kwargs, record_dim(meta))})


def record_dim(meta: Mapping[str, Any]) -> int:
    """2 or 3: a training record's dimension (its ``dim``, else its ``env_id``)."""
    if meta.get("dim") in (2, 3):
        return int(meta["dim"])
    env_id = meta.get("env_id")
    if isinstance(env_id, str) and ("2D" in env_id or "3D" in env_id):
        return 2 if "2D" in env_id else 3
    raise ValueError(f"training record: no dim (2 or 3) and no RadarAvoid env_id, got {env_id!r:.80}")


def trained_as(policy: str) -> str:
    """The trained policy a bench name deploys: ``memshield:x`` and ``shielded:x`` -> ``agent:x``, ``*-run:l`` -> ``run:l``."""
    kind, _, key = policy.partition("@")[0].partition(":")
    return f"{'run' if kind.endswith('run') else 'agent'}:{key}"


def held_out(
    summary: Sequence[Mapping[str, Any]],
    field_families: Mapping[str, str],
    trained: Mapping[str, Iterable[str]],
    min_families: int = 2,
) -> list[dict]:
    """Each learned row on a field whose family its policy never trained on, beside the best law.

    Only policies trained on at least ``min_families`` families count (by default those of a field
    mix): for a specialist of one family every other field is "held out", and the table would
    only repeat the all-round one.

    :param field_families: field label -> family (:func:`family` of the case's kwargs).
    :param trained: trained policy (``agent:x``, ``run:l``) -> its families (:func:`trained_families`);
        a policy missing here is left out (its training fields are unknown).
    :returns: rows ``policy``, ``field``, ``family``, ``success``, ``success_lo``, ``success_hi``,
        ``collision``, ``law``, ``law_success``, ``law_collision``, ``met``.
    """
    laws = best_laws(summary)
    out = []
    for policy, rows in learned_rows(summary).items():
        seen: Optional[Iterable[str]] = trained.get(trained_as(policy))
        if seen is None:
            continue
        seen = frozenset(seen)
        if len(seen) < min_families:
            continue
        for r in rows:
            fam = field_families.get(r["field"])
            if fam is None or fam in seen or r["field"] not in laws:
                continue
            law = laws[r["field"]]
            out.append(
                {
                    "policy": policy,
                    "field": r["field"],
                    "family": fam,
                    "success": r["success"],
                    "success_lo": r["success_lo"],
                    "success_hi": r["success_hi"],
                    "collision": r["collision"],
                    "law": law["policy"],
                    "law_success": law["success"],
                    "law_collision": law["collision"],
                    "met": meets(r, law)[0],
                }
            )
    return out


def _pct(x: float) -> str:
    return f"{100 * x:.0f}%"


def markdown_sections(allround_rows: Sequence[dict], held_rows: Sequence[dict]) -> list[str]:
    """bench.md's "One policy on every field" and "Held-out field families" sections (lines)."""
    lines: list[str] = []
    if allround_rows:
        lines += [
            "**One policy on every field** (each learned policy as deployed against the best law of each "
            "field it flew, by the targets' rule: >= +10 points where that law is below 90%, not below it "
            "elsewhere, and no more collisions):",
            "",
            "| policy | fields met | missed (success gap in points, needed; collisions vs the law's) |",
            "|---|---|---|",
        ]
        for a in allround_rows:
            miss = "; ".join(
                f"{m['field']} {m['gap_points']:+.0f} (>= {m['needed_points']:+.0f}), "
                f"coll. {_pct(m['collision'])} vs {_pct(m['law_collision'])}"
                for m in a["missed"]
            )
            lines.append(f"| {a['policy']} | {a['met']} of {a['fields']} | {miss or '-'} |")
        lines.append("")
    if held_rows:
        lines += [
            "**Held-out field families** (each policy trained on a mix of field families, on the fields "
            "whose generator appears nowhere in its mix; `empty` is the open field of the swap):",
            "",
            "| policy | field (family) | success [95% Wilson] | coll. | best law | success | coll. | met |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for h in held_rows:
            lines.append(
                f"| {h['policy']} | {h['field']} ({h['family']}) | {_pct(h['success'])} "
                f"[{_pct(h['success_lo'])}, {_pct(h['success_hi'])}] | {_pct(h['collision'])} | {h['law']} | "
                f"{_pct(h['law_success'])} | {_pct(h['law_collision'])} | {'yes' if h['met'] else 'no'} |"
            )
        lines.append("")
    return lines
