"""A Fig.-4-style plot of a replay: signals with the model's goals, locations, rewards.

The paper's Fig. 4 shows the monitored values (TrackPos, SpeedX, Damage) over time
with the goals of the reward model as red lines. :func:`plot_data` collects the same
facts from a replay as plain JSON (it is stored in ``replay.json`` under ``"plot"``,
so tests check the data, not pixels) and :func:`draw_plot` draws them:

- one panel per monitored signal: the trace's values (solid), the simulator's
  achieved values where the trace was driven in highway-env (dashed), and the goal
  lines (red);
- one band per automaton, coloured by its location at each step (the monitor's);
- the per-automaton rewards and the combined reward (bold);
- the violating (or witnessing) step marked by a vertical line on every panel;
- for a lasso (shown unrolled, a few rounds), each round of the loop as a shaded span
  on every panel, labelled ``loop 1``, ``loop 2``, ... (the prefix unshaded);
- the steps at which the reals and float64 differ (:mod:`movemo.replay.float_diff`) as
  magenta spans on every panel, the reals' combined reward beside the monitor's there,
  and a title line saying where they differ or that they do not;
- for a violated ``A[]`` whose result carries a ``"region"`` (the set of last-step
  signal values that violate, :mod:`movemo.verify.region`), its intervals as shaded
  bands on the panels of those signals, at the last step, with the region's text in
  the title.

Goal lines come from the model, not from a list of TORCS names, wherever possible:
a constant compared with a signal in a guard or function (``x > limit``,
``abs(trackPos) <= centerLimit`` gives ±centerLimit, ``trackPos < -roadEdge``) is a
line on that signal's panel. Two goals are written as arguments, not comparisons,
so they are named in :data:`GOAL_HINTS` (used only where the model has the names):
``goalSpeedStraight``/``goalSpeedCurve`` on ``speedX`` and the variable ``goalPos``
(drawn as a series) on ``trackPos``.
"""

from __future__ import annotations

import re
from fractions import Fraction
from pathlib import Path
from typing import Any

from movemo.lang.model import Model

__all__ = ["plot_data", "draw_plot", "goal_lines", "region_bands", "GOAL_HINTS", "PREFERRED_SIGNALS"]

#: Signals plotted first, in the paper's order, when the model has them.
PREFERRED_SIGNALS = ("trackPos", "speedX", "angle", "damage")
#: Goals that a model states as function arguments rather than comparisons:
#: signal -> constant names (lines) and variable names (series).
GOAL_HINTS: dict[str, dict[str, tuple[str, ...]]] = {
    "speedX": {"constants": ("goalSpeedStraight", "goalSpeedCurve"), "variables": ()},
    "trackPos": {"constants": (), "variables": ("goalPos",)},
}
_MAX_PANELS = 6
_CMP = r"(<=|>=|<|>|==)"


def _model_texts(model: Model) -> list[str]:
    texts = [e.guard_text for a in model.automata for e in a.edges]
    texts += [body for _, _, body in model.functions]
    return texts


def goal_lines(model: Model, signal: str) -> list[dict]:
    """Goal lines for one signal: ``{"value", "label", "constant"}``, sorted by value."""
    consts = dict(model.constants)
    name = re.escape(signal)
    sig = rf"(?<![\w.]){name}(?![\w\[])"
    # (pattern, which group is the constant, signs): abs(s) <= c gives +-c;
    # s < -c gives -c; c < s and s < c give +c.
    patterns = [
        (re.compile(rf"abs\(\s*{name}\s*\)\s*{_CMP}\s*(\w+)"), 2, lambda m: (1, -1)),
        (re.compile(rf"{sig}\s*{_CMP}\s*(-?)\s*(\w+)"), 3,
         lambda m: (-1,) if m.group(2) == "-" else (1,)),
        (re.compile(rf"(\w+)\s*{_CMP}\s*{sig}"), 1, lambda m: (1,)),
    ]
    found: dict[tuple[str, int], None] = {}
    for text in _model_texts(model):
        for pat, group, signs in patterns:
            for m in pat.finditer(text):
                if m.group(group) in consts:
                    for sgn in signs(m):
                        found[(m.group(group), sgn)] = None
    for cname in GOAL_HINTS.get(signal, {}).get("constants", ()):
        if cname in consts:
            found[(cname, 1)] = None
    lines = [{"value": float(sgn * consts[c]), "constant": c,
              "label": ("-" if sgn < 0 else "") + c} for c, sgn in found]
    return sorted(lines, key=lambda d: (d["value"], d["label"]))


def _signals_to_plot(model: Model, steps: list[dict], prop_text: str, first: tuple[str, ...] = ()) -> list[str]:
    """Flat signal keys to draw: the paper's first, then what varies or the query names.

    Vector elements (``track[9]``) count like scalars, so a model whose signals are
    all vectors still gets its panels; a model whose signals never vary and are not
    named gets its first signal, so that the plot always has one.
    """
    keys = [el.key for el in model.signal_elements]
    chosen = [s for s in PREFERRED_SIGNALS if s in keys]
    chosen += [s for s in first if s in keys and s not in chosen][:max(0, _MAX_PANELS - len(chosen))]
    for key in keys:
        if key in chosen:
            continue
        values = {st["signals"][key] for st in steps}
        base = key.split("[")[0]
        named = re.search(rf"(?<![\w.]){re.escape(key)}(?![\w\[])", prop_text) or (
            base != key and re.search(rf"(?<![\w.]){re.escape(base)}(?!\w)", prop_text))
        if len(values) > 1 or named:
            chosen.append(key)
    if not chosen and keys:
        chosen.append(keys[0])
    return chosen[:_MAX_PANELS]


# region.py prints exact boundaries: decimals, `p/q`, or `~x` (rounded, marked)
_NUM = r"~?[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?:/\d+)?"
_NAME = r"[A-Za-z_]\w*(?:\[\d+\])?"
_REGION = re.compile(r"violated for (?P<conds>.*?)(?: \((?:[^()]*: any|a slice through the trace[^()]*)\))?")
_BETWEEN = re.compile(rf"(?P<lo>{_NUM}) (?P<lop><=?) (?P<name>{_NAME}) (?P<hip><=?) (?P<hi>{_NUM})")
_EQUALS = re.compile(rf"(?P<name>{_NAME}) == (?P<v>{_NUM})")
_IN = re.compile(rf"(?P<name>{_NAME}) in (?P<set>.+)")
_PIECE = re.compile(rf"(?P<l>[\[(])(?P<lo>{_NUM}), (?P<hi>{_NUM})(?P<r>[\])])|\{{(?P<vals>[^{{}}]*)\}}")


def _val(text: str) -> float:
    return float(Fraction(text.strip().lstrip("~")))


def region_bands(text: str) -> dict[str, list[dict]] | None:
    """The intervals of a region text (:mod:`movemo.verify.region` writes it), per signal key:
    ``[{"lo", "hi", "lo_closed", "hi_closed"}]`` (a point is ``lo == hi``). None for a
    text that is not a region's (nothing is drawn then; the text is still shown).

    >>> region_bands("violated for 1 < trackPos <= 1.001 (speedX, the other signals: any)")
    {'trackPos': [{'lo': 1.0, 'hi': 1.001, 'lo_closed': False, 'hi_closed': True}]}
    """
    m = _REGION.fullmatch(text.strip())
    if not m:
        return None
    if m.group("conds") == "every value":
        return {}
    out: dict[str, list[dict]] = {}
    for cond in m.group("conds").split(" && "):
        if (b := _BETWEEN.fullmatch(cond)):
            out[b.group("name")] = [{"lo": _val(b.group("lo")), "hi": _val(b.group("hi")),
                                     "lo_closed": b.group("lop") == "<=", "hi_closed": b.group("hip") == "<="}]
        elif (e := _EQUALS.fullmatch(cond)):
            v = _val(e.group("v"))
            out[e.group("name")] = [{"lo": v, "hi": v, "lo_closed": True, "hi_closed": True}]
        elif (i := _IN.fullmatch(cond)):
            pieces = []
            for p in re.split(r" ∪ ", i.group("set")):
                pm = _PIECE.fullmatch(p.strip())
                if not pm:
                    return None
                if pm.group("vals") is not None:
                    for item in pm.group("vals").split(","):
                        v = _val(item)
                        pieces.append({"lo": v, "hi": v, "lo_closed": True, "hi_closed": True})
                else:
                    pieces.append({"lo": _val(pm.group("lo")), "hi": _val(pm.group("hi")),
                                   "lo_closed": pm.group("l") == "[", "hi_closed": pm.group("r") == "]"})
            out[i.group("name")] = pieces
        else:
            return None
    return out


def _region_data(text: Any, steps: list[dict]) -> dict | None:
    if not isinstance(text, str) or not text.strip() or not steps:
        return None
    bands = region_bands(text)
    return {"text": text, "step": steps[-1]["k"], "bands": bands or {},
            "slice": "slice through the trace" in text, "parsed": bands is not None}


def _loop_data(lasso: dict | None, steps: list[dict], dt: float) -> dict | None:
    """The rounds of a lasso's loop among the (unrolled) steps, as time spans."""
    if lasso is None or not steps:
        return None
    k, length = lasso["loop_start"], lasso["loop_length"]
    last = steps[-1]["k"]
    rounds: list[dict] = []
    start = k
    while start + length - 1 <= last:
        rounds.append({"round": len(rounds) + 1, "first_step": start, "last_step": start + length - 1,
                       "t0": (start - 0.5) * dt, "t1": (start + length - 0.5) * dt})
        start += length
    return {"loop_start": k, "loop_length": length, "closes": lasso["closes"], "rounds": rounds,
            "loop_reward": lasso.get("loop_reward"), "problem": lasso.get("problem")}


def _float_diff_data(fd: dict | None, steps: list[dict]) -> dict | None:
    """The steps at which the reals and float64 differ (:mod:`movemo.replay.float_diff`),
    with what differs there and the reals' combined reward where that differs."""
    if fd is None:
        return None
    shown = {s["k"] for s in steps}
    marked = [s for s in fd["steps"] if s["k"] in shown]
    return {"none": fd["none"], "differing": fd["differing"], "steps": [s["k"] for s in marked],
            "what": {str(s["k"]): sorted({d["what"] for d in s["differences"]}) for s in marked},
            "reward_exact": {str(s["k"]): d["exact"] for s in marked for d in s["differences"]
                             if d["what"] == "reward" and d["name"] == "reward"},
            "message": fd["message"]}


def plot_data(model: Model, replay: dict, sim: dict | None = None, lasso: dict | None = None,
              region: Any = None) -> dict:
    """The plot's facts from a replay's JSON (``ReplayResult.to_json()``) and the sim's.

    Returns a dict with ``time`` [s], ``k``, ``signals`` (name -> trace values),
    ``sim_signals`` (name -> achieved values, if ``sim``), ``goal_lines`` (name ->
    lines), ``goal_series`` (signal -> {variable: values}), ``locations`` (automaton
    -> location per step, from the monitor), ``location_names``, ``rewards``
    (automaton and ``reward`` -> values, monitor), ``sim_rewards``, ``hit_step``
    (k of the first violating/witnessing step under the monitor, or the reals') and
    ``hit_meaning``; with ``lasso`` (the replay's lasso section; ``replay`` then holds
    the unrolled steps) ``loop`` (the rounds as steps and time spans), with ``region``
    (a violated ``A[]``'s region text) ``region`` (``text``, the last ``step``, ``bands``
    per signal from :func:`region_bands`), and ``float_diff`` (the steps at which the reals
    and float64 differ, what differs, the reals' combined reward there; None for a replay
    without the comparison).
    """
    steps = replay["steps"]
    dt = float(replay.get("dt", model.dt))
    reg = _region_data(region, steps)
    names = _signals_to_plot(model, steps, replay.get("query", ""), tuple(reg["bands"]) if reg else ())
    data: dict[str, Any] = {
        "k": [s["k"] for s in steps],
        "time": [s["k"] * dt for s in steps],
        "signals": {n: [s["signals"][n] for s in steps] for n in names},
        "goal_lines": {n: goal_lines(model, n) for n in names},
        "goal_series": {},
        "locations": {a.name: [s["monitor"]["locations"][a.name] for s in steps]
                      for a in model.automata},
        "location_names": {a.name: list(a.location_names) for a in model.automata},
        "rewards": {key: [s["monitor"]["rewards"][key] for s in steps]
                    for key in [a.name for a in model.automata] + ["reward"]},
        "hit_step": replay.get("monitor_hit") or replay.get("exact_hit"),
        "hit_meaning": replay.get("hit_meaning", "violation"),
        "query": replay.get("query", ""),
        "loop": _loop_data(lasso, steps, dt),
        "region": reg,
        "float_diff": _float_diff_data(replay.get("float_diff"), steps),
    }
    for n in names:
        for var in GOAL_HINTS.get(n, {}).get("variables", ()):
            if any(v.name == var for v in model.variables):
                data["goal_series"].setdefault(n, {})[var] = [
                    s["float64"]["variables"][var] for s in steps]
    if sim is not None:
        sim_steps = sim["steps"]
        # only the signals the simulator produced (the others are the trace's own)
        data["sim_signals"] = {n: [s["achieved"][n] for s in sim_steps] for n in names
                               if sim_steps and n in sim_steps[0]["achieved"]}
        if sim.get("replay"):
            data["sim_rewards"] = {key: [s["monitor"]["rewards"][key] for s in sim["replay"]["steps"]]
                                   for key in data["rewards"]}
            data["sim_hit_step"] = sim["replay"].get("monitor_hit")
    return data


def draw_plot(data: dict, path: str | Path, title: str = "") -> Path:
    """Draw :func:`plot_data`'s facts to a PNG (matplotlib, Agg backend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(data["signals"])
    autos = list(data["locations"])
    n_rows = len(names) + 2
    heights = [2.0] * len(names) + [0.35 * len(autos) + 0.6, 2.4]
    fig, axes = plt.subplots(n_rows, 1, sharex=True, figsize=(9, sum(heights) + 0.8),
                             gridspec_kw={"height_ratios": heights})
    t = data["time"]
    dt = (t[1] - t[0]) if len(t) > 1 else ((t[0] if t else 0.0) or 1.0)  # no step: undefined at step 1
    # (a hit at a step the plot has no column of: the reals' hit where float64 is undefined)
    hit_t = t[data["k"].index(data["hit_step"])] if data["hit_step"] in data["k"] else None
    for ax, name in zip(axes, names):
        _signal_panel(ax, data, name, t)
    _location_bands(axes[len(names)], data, autos, t, dt)
    _reward_panel(axes[-1], data, t)
    for ax in axes:
        if hit_t is not None:
            ax.axvline(hit_t, color="crimson", lw=1.6, ls=":", zorder=5)
    if data.get("loop"):
        _loop_spans(axes, data["loop"])
    if data.get("float_diff"):
        _float_diff_marks(axes, data, t, dt)
        title = (title or data.get("query", "")) + "\n" + _float_diff_title(data["float_diff"])
    if data.get("region"):
        title = (title or data.get("query", "")) + "\nregion (last step): " + data["region"]["text"]
    if hit_t is not None:
        axes[0].annotate(data["hit_meaning"], (hit_t, 1.0), xycoords=("data", "axes fraction"),
                         xytext=(4, -12), textcoords="offset points", color="crimson", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title or data.get("query", ""), fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _float_diff_title(fd: dict) -> str:
    if fd["none"]:
        return "reals vs float64: no difference"
    ks = fd["steps"]
    shown = ", ".join(map(str, ks[:8])) + (" ..." if len(ks) > 8 else "")
    return f"reals vs float64: differ at {fd['differing']} step(s) (marked): {shown}"


def _float_diff_marks(axes, data: dict, t: list[float], dt: float) -> None:
    """Each step at which the reals and float64 differ: a magenta span on every panel, and on
    the reward panel the reals' combined reward where it differs from the monitor's."""
    fd = data["float_diff"]
    index = {k: i for i, k in enumerate(data["k"])}
    for j, k in enumerate(fd["steps"]):
        x = t[index[k]]
        for ax in axes:
            ax.axvspan(x - dt / 2, x + dt / 2, color="magenta", alpha=0.12, lw=0, zorder=0,
                       gid=f"float-diff-{k}", label="reals ≠ float64" if ax is axes[-1] and j == 0 else None)
    exact = [(t[index[int(k)]], v) for k, v in fd["reward_exact"].items() if isinstance(v, (int, float))]
    if exact:
        axes[-1].plot([x for x, _ in exact], [v for _, v in exact], ls="none", marker="D", ms=5,
                      mfc="none", color="magenta", label="reward over the reals (differs)", zorder=6)
        axes[-1].legend(fontsize=6, ncol=3, loc="best")


def _loop_spans(axes, loop: dict) -> None:
    """One shaded span per round of a lasso's loop, alternating shades, labelled on top."""
    for r in loop["rounds"]:
        shade = "tab:purple" if r["round"] % 2 else "tab:olive"
        for ax in axes:
            ax.axvspan(r["t0"], r["t1"], color=shade, alpha=0.10, lw=0, zorder=0, gid=f"loop-{r['round']}")
        axes[0].annotate(f"loop {r['round']}", ((r["t0"] + r["t1"]) / 2, 1.0), xycoords=("data", "axes fraction"),
                         xytext=(0, 2), textcoords="offset points", ha="center", va="bottom", fontsize=7,
                         color="purple")


def _region_band(ax, data: dict, name: str, t: list[float]) -> None:
    """The violating intervals of ``name`` at the last step: bands (points as lines) over its
    column. A band too thin to see at the panel's scale (``1 < trackPos < 1.001`` on a
    panel from -1 to 1) also gets a thick marker line and its interval written beside it."""
    reg = data.get("region")
    if not reg or name not in reg["bands"]:
        return
    k = data["k"].index(reg["step"])
    dt = (t[1] - t[0]) if len(t) > 1 else (t[0] / data["k"][0] if t and data["k"][0] else 1.0)
    x0, x1 = t[k] - dt / 2, t[k] + dt / 2
    lo_y, hi_y = ax.get_ylim()
    for j, b in enumerate(reg["bands"][name]):
        label = "violating region (last step)" if j == 0 else None
        if b["hi"] > b["lo"]:
            ax.fill_between([x0, x1], b["lo"], b["hi"], color="orange", alpha=0.45, lw=0, label=label,
                            gid=f"region-{name}-{j}", zorder=1)
            ax.axhspan(b["lo"], b["hi"], color="orange", alpha=0.08, lw=0, zorder=0)
        else:
            ax.hlines(b["lo"], x0, x1, colors="orange", lw=3, label=label, gid=f"region-{name}-{j}")
        if b["hi"] - b["lo"] < 0.02 * (hi_y - lo_y):
            mid = (b["lo"] + b["hi"]) / 2
            ax.hlines(mid, x0, x1, colors="darkorange", lw=5, alpha=0.9, zorder=2)
            text = (f"{'[' if b['lo_closed'] else '('}{b['lo']:.6g}, {b['hi']:.6g}{']' if b['hi_closed'] else ')'}"
                    if b["hi"] > b["lo"] else f"{b['lo']:.6g}")
            ax.annotate(text, (t[k], mid), xytext=(4, -14), textcoords="offset points", fontsize=7,
                        color="darkorange", va="top", ha="left")


def _signal_panel(ax, data: dict, name: str, t: list[float]) -> None:
    ax.plot(t, data["signals"][name], marker="o", ms=3, color="tab:blue", label="trace")
    if name in data.get("sim_signals", {}):
        sim = data["sim_signals"][name][:len(t)]  # the simulator drove the undefined last step too
        ax.plot(t[:len(sim)], sim, ls="--", marker="x", ms=4, color="tab:green",
                label="simulator")
    for line in data["goal_lines"].get(name, []):
        ax.axhline(line["value"], color="red", lw=1.0, alpha=0.8)
        ax.annotate(line["label"], (1.0, line["value"]), xycoords=("axes fraction", "data"),
                    xytext=(2, 0), textcoords="offset points", color="red", fontsize=7,
                    va="center")
    for var, values in data["goal_series"].get(name, {}).items():
        ax.step(t, values, where="mid", color="red", ls="--", lw=1.0, label=var)
    _region_band(ax, data, name, t)  # after the data: its scale tells whether a band is visible
    ax.set_ylabel(name, fontsize=8)
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)


def _runs(values: list[str]) -> list[tuple[int, int, str]]:
    """Maximal runs of equal values: (first index, end index, value)."""
    runs: list[tuple[int, int, str]] = []
    for i, v in enumerate(values):
        if runs and runs[-1][2] == v:
            runs[-1] = (runs[-1][0], i + 1, v)
        else:
            runs.append((i, i + 1, v))
    return runs


_MAX_LABELS = 60  # per automaton; a long trace changes location thousands of times


def _location_bands(ax, data: dict, autos: list[str], t: list[float], dt: float) -> None:
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("tab10")
    for row, auto in enumerate(autos):
        names = data["location_names"][auto]
        runs = _runs(data["locations"][auto])
        # one broken bar per location (a bar per step costs ~4 ms: 40 s for 10k steps)
        for loc in dict.fromkeys(r[2] for r in runs):
            spans = [(t[i] - dt / 2, (j - i) * dt) for i, j, v in runs if v == loc]
            ax.broken_barh(spans, (row - 0.4, 0.8), facecolors=cmap(names.index(loc) % 10),
                           edgecolor="white", lw=0.5)
        # label the location at each change so the colours need no legend
        for i, _, loc in runs[:_MAX_LABELS]:
            ax.text(t[i] - dt / 2 + 0.02 * dt, row, loc, fontsize=6, va="center", color="black")
    ax.set_yticks(range(len(autos)))
    ax.set_yticklabels(autos, fontsize=7)
    ax.set_ylim(len(autos) - 0.5, -0.5)  # first automaton on top
    ax.set_ylabel("location", fontsize=8)


def _reward_panel(ax, data: dict, t: list[float]) -> None:
    for key, values in data["rewards"].items():
        if key == "reward":
            continue
        ax.plot(t, values, lw=1.0, marker=".", label=key)
    ax.plot(t, data["rewards"]["reward"], lw=2.4, color="black", label="reward (combined)")
    if "sim_rewards" in data:
        sim = data["sim_rewards"]["reward"][:len(t)]  # shorter where the simulator's run is undefined earlier
        ax.plot(t[:len(sim)], sim, lw=1.6, ls="--", color="tab:green",
                label="reward on simulator signals")
    ax.axhline(0.0, color="grey", lw=0.8)
    ax.set_ylabel("reward", fontsize=8)
    ax.legend(fontsize=6, ncol=3, loc="best")
    ax.grid(alpha=0.3)
