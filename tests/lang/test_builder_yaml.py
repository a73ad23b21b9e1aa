"""``ModelBuilder.yaml_text``: what a builder was given, written as a model file that reads back the same."""

from hypothesis import HealthCheck, given, settings

from movemo.fuzz.generator import generate_model, model_specs
from movemo.lang import build
from movemo.lang.expr import to_text
from movemo.lang.loader import loads_model
from movemo.lang.model import Model


def _filled_builder(text: str, monkeypatch) -> tuple[Model, build.ModelBuilder]:
    """The model of ``text`` and the builder the loader filled for it."""
    seen: list[build.ModelBuilder] = []
    original = build.ModelBuilder.build

    def recording(self):
        seen.append(self)
        return original(self)

    monkeypatch.setattr(build.ModelBuilder, "build", recording)
    model = loads_model(text, "m.yaml")
    monkeypatch.undo()
    return model, seen[-1]


def _summary(m: Model) -> tuple:
    return (m.name, m.dt, m.constants, [(s.name, s.lo, s.hi, s.shape, s.typical) for s in m.signals],
            [(v.name, v.type, v.init, v.range) for v in m.variables], m.clocks,
            [(a.name, a.initial, a.location_names, len(a.edges)) for a in m.automata],
            m.reward_kind, m.weights, [to_text(e) for e in m.program.expressions()])


def _check(text: str, monkeypatch) -> None:
    model, b = _filled_builder(text, monkeypatch)
    again = loads_model(b.yaml_text("a comment"), "again.yaml")
    assert _summary(again) == _summary(model)


def test_generated_models_read_back_the_same(monkeypatch):
    for seed in range(12):
        _check(generate_model(seed).yaml(), monkeypatch)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(model_specs())
def test_any_generated_model_reads_back_the_same(monkeypatch, spec):
    _check(spec.yaml(), monkeypatch)


def test_comment_heads_the_text(monkeypatch):
    b = build.ModelBuilder("m")
    b.signal("x", 0, "1/3", typical=0.25)
    b.signal("v", -1, 1, shape=3, typical=[0, 0.5, 1])
    b.automaton("A", "s").location("s", reward="x + v[2]")
    b.reward_weights({"A": "1/3"})
    text = b.yaml_text("first\nnote: second")
    assert text.startswith("# first\n# note: second\n")
    m = loads_model(text)
    assert m.signals[0].hi * 3 == 1 and m.weights[0][1] * 3 == 1
    assert [s.typical for s in m.signals] == [(0.25,), (0, 0.5, 1)]
    _check(text, monkeypatch)
