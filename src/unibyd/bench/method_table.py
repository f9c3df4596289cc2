"""What each benchmark method is, read off its resolved config (`unibyd bench methods [--json]`):
its mechanisms, its learning signals, the extensions it has on, and every field in which it differs
from `unibyd-paper` (the paper's method exactly), so anyone can check a method against its name."""

from __future__ import annotations

import dataclasses
from typing import Any

from unibyd.bench.methods import METHODS
from unibyd.mdp.rewards import Term
from unibyd.rl.extensions import active
from unibyd.rl.runner import TrainConfig


def flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    """Dotted field path -> value of a nested dataclass (a `Term` stays one value)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        path = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(v) and not isinstance(v, Term):
            out |= flatten(v, path + ".")
        else:
            out[path] = v
    return out


def config_diff(a: TrainConfig, b: TrainConfig) -> dict[str, tuple[Any, Any]]:
    """Field path -> (a's value, b's) where two configs differ."""
    fa, fb = flatten(a), flatten(b)
    return {k: (fa[k], fb[k]) for k in fa if fa[k] != fb[k]}


def _json(v: Any) -> Any:
    if isinstance(v, Term):
        return {"weight": v.weight, "sensitivity": v.sensitivity}
    if isinstance(v, tuple):
        return list(v)
    if isinstance(v, float) and v == float("inf"):
        return "inf"
    return v if isinstance(v, bool | int | float | str | type(None)) else str(v)


def signals(cfg: TrainConfig) -> list[str]:
    """The learning signals of a config: reward terms with a weight, the goal reward, behaviour cloning."""
    r = cfg.env.reward
    out = [f.name for f in dataclasses.fields(r) if isinstance(getattr(r, f.name), Term) and getattr(r, f.name).weight]
    if r.contact_force:
        out.append("contact_force")
    if r.power:
        out.append("power_penalty")
    if r.task:
        out.append("task (DexMachina product)")
    if "action" in out and not (cfg.env.shadow.enabled and cfg.env.shadow.blend):
        out.remove("action")  # it acts only while actions are blended
    if cfg.curriculum.w_goal_max > 0 and r.goal_bonus > 0:
        out.append("goal")
    if cfg.ppo.c_bc > 0 and cfg.env.shadow.enabled and cfg.env.shadow.blend:
        out.append("behaviour_cloning")
    return out


def describe(name: str, base: TrainConfig | None = None) -> dict[str, Any]:
    """One method's effective switches (`base`: the config it is built from, default `TrainConfig()`)."""
    m = METHODS[name]
    row: dict[str, Any] = {"method": name, "mechanism": m.mechanism, "trains": m.config is not None,
                           "stages": 2 if m.imitator else (1 if m.config is not None else 0)}  # fmt: skip
    if m.config is None:
        return row
    base = base or TrainConfig()
    cfg = m.config(base)
    s, c = cfg.env.shadow, cfg.curriculum
    row["switches"] = {
        "action_blending": s.enabled and s.blend,
        "object_support": s.enabled and s.support,
        "goal_reward": c.w_goal_max > 0 and cfg.env.reward.goal_bonus > 0,
        "annealing": c.anneal and c.w_goal_max > 0,
        "failure_phase": c.failure_phase,
        "entropy_start": c.entropy_start,
        "bound_loss": cfg.ppo.c_bound,
        "behaviour_cloning": cfg.ppo.c_bc if s.enabled and s.blend else 0.0,
    }
    row["signals"] = signals(cfg)
    row["extensions_on"] = [k for k, on in active(cfg).items() if on]
    paper = METHODS["unibyd-paper"].config
    assert paper is not None
    row["differs_from_unibyd_paper"] = {k: [_json(x), _json(y)] for k, (x, y) in config_diff(paper(base), cfg).items()}
    return row


def method_rows(names: list[str] | None = None) -> list[dict[str, Any]]:
    return [describe(n) for n in (names or list(METHODS))]


def text_table(rows: list[dict[str, Any]]) -> str:
    """A plain-text listing: one block a method."""
    lines = []
    for r in rows:
        lines.append(f"{r['method']}: {r['mechanism']}")
        if not r["trains"]:
            lines.append("  trains nothing")
            continue
        sw = r["switches"]
        on = [k for k in ("action_blending", "object_support", "goal_reward", "annealing") if sw[k]]
        lines.append(f"  mechanisms: {', '.join(on) or 'none'}; failure phase {sw['failure_phase']}; entropy "
                     f"{sw['entropy_start']:g}; bound {sw['bound_loss']:g}; "
                     f"behaviour cloning {sw['behaviour_cloning']:g}")  # fmt: skip
        lines.append(f"  signals: {', '.join(r['signals']) or 'none'}")
        lines.append(f"  extensions on: {', '.join(r['extensions_on']) or 'none'}")
        lines.append(f"  differs from unibyd-paper in {len(r['differs_from_unibyd_paper'])} fields")
    return "\n".join(lines)
