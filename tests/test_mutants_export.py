"""Tests written to kill the mutants of ``proleg.export`` that mutation testing left alive.

The C literals' digits and their range, the refusals' exact messages and bounds, the
provenance block every target writes, the header's control step, the source's optional
lines, the JSON document's keys and its test vectors (docs/testing.md, "Mutation testing").
No compiler needed: ``test_export.py`` compiles and runs the exports.
"""

import dataclasses
import hashlib
import json
import re
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest

from proleg import __version__
from proleg.export.c_target import c_files, check_float_range, header, literal, source
from proleg.export.json_target import STEP, TEST_VECTOR_STEPS, json_document
from proleg.export.micropython_target import micropython_module
from proleg.export.model import ExportRefused, check_covered, export_model, synthetic_pad_forces
from proleg.export.targets import export_files
from proleg.formats.policy_file import load_policy

TRAINED = Path(__file__).parent / "data" / "run_before_task_refactor" / "policy.json"


@pytest.fixture(scope="module")
def model():
    return export_model(load_policy(TRAINED))


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (0.0, "0.0f"),  # zero is written positionally
        (1.0, "1.0f"),  # trailing zero kept
        (0.5, "0.5f"),
        (2.0**-13, "0.00012207031f"),  # above 1e-4: positional
        (2.0**-14, "6.1035156e-05f"),  # below 1e-4: scientific
        (1e-5, "1e-05f"),  # no "1.e-05"
        (999999.0, "999999.0f"),
        (1e6, "1e+06f"),  # 1e6 and above: scientific
    ],
)
def test_float_literals_are_the_shortest_digits_in_their_notation(value, text):
    assert literal(value, "float") == text
    assert float(literal(value, "double")) == value and not literal(value, "double").endswith("f")


def test_a_constant_beyond_float_is_refused_without_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's overflow warning would be an error here
        with pytest.raises(ValueError, match=re.escape("the constant 1e+39 is beyond float's")):
            literal(1e39, "float")
        with pytest.raises(ValueError, match=r"^cannot export the non-finite constant inf$"):
            literal(float("inf"), "double")
        weights = np.zeros((8, 6))
        weights[2, 3] = -1e39
        with pytest.raises(ExportRefused) as refused:
            check_float_range(weights)
    assert str(refused.value) == (
        "weights[2][3] = -1e+39 is beyond float's range (±3.40282e+38); "
        "export with --precision double"
    )


def test_the_c_files_refuse_an_unknown_precision(model):
    with pytest.raises(ValueError) as refused:
        c_files(model, "half")
    assert str(refused.value) == "precision must be one of ('double', 'float'), got 'half'"


def test_every_target_writes_the_provenance_block(model):
    files = export_files(TRAINED, "c", "float")
    sha = hashlib.sha256(TRAINED.read_bytes()).hexdigest()
    for text in files.values():
        lines = text.splitlines()
        assert " * Exported by proleg " + __version__ + " (--target c --precision float);" in text
        assert f" * Policy file: {TRAINED}" in lines and f" * Its SHA-256: {sha}" in lines
        first = next(i for i, line in enumerate(lines) if line.startswith(" * Trained with: "))
        block = []
        for line in lines[first:]:
            if not (line == " * Trained with: " or line.startswith((" * Trained", " *   "))):
                break
            block.append(line)
        options = [
            f"{section}.{key}={value!r}"
            for section, values in model.trained_with.items()
            for key, value in values.items()
        ]
        wrapped = textwrap.wrap("Trained with: " + ", ".join(options), 88, subsequent_indent="  ")
        assert block == [f" * {line}".rstrip() for line in wrapped]
        assert len(block) > 1 and max(len(line) for line in block) > 3 + 70  # wrapped at 88
    # without a policy file's path (a model built in code): no such lines
    bare = header(model, "double")
    assert "Policy file" not in bare and "SHA-256" not in bare
    assert " * Exported by proleg " + __version__ + " (--target c --precision double);" in bare
    assert "(--target c --precision double)" in source(model, "double")


def test_the_header_s_control_step_is_a_double_and_only_when_known(model):
    timed = dataclasses.replace(model, control_step_s=0.05)
    assert "#define PROLEG_CONTROL_STEP_S 0.05\n" in header(timed, "float")
    untimed = header(model, "float")
    assert "PROLEG_CONTROL_STEP_S" not in untimed
    assert f"#define PROLEG_N_JOINTS {model.n_joints}\n\n/** The controller's state" in untimed


def test_the_source_refuses_what_c_cannot_hold_by_name(model):
    with pytest.raises(ValueError, match=r"^policy.inputs = 'bogus' has no C expression$"):
        source(dataclasses.replace(model, inputs="bogus"), "double")
    message = r"^the filter window and the period must be below 2\*\*31 control steps$"
    for name in ("window_steps", "period_steps"):
        for good in (1, 2**31 - 1):
            source(dataclasses.replace(model, **{name: good}), "double")
        for bad in (0, 2**31):
            with pytest.raises(ValueError, match=message):
                source(dataclasses.replace(model, **{name: bad}), "double")


def test_the_source_writes_the_bias_and_the_unused_touch_only_where_needed(model):
    plain = source(model, "double")
    assert not model.use_bias and "the bias unit (policy.use_bias)" not in plain
    assert "(void)periodic_touch;" not in plain
    assert "(void)periodic_touch;" in source(dataclasses.replace(model, inputs="contact"), "double")
    threshold = literal(model.touch_threshold_n, "double")
    assert f"proleg_touch_threshold_n = {threshold};" in plain
    assert f"proleg_touch_threshold_n = {literal(model.touch_threshold_n, 'float')};" in source(
        model, "float"
    )


def test_the_micropython_module_s_provenance_and_control_step():
    text = export_files(TRAINED, "micropython", control_step_s=0.05)["proleg_controller.py"]
    sha = hashlib.sha256(TRAINED.read_bytes()).hexdigest()
    assert f"Exported by proleg {__version__} (--target micropython); do not edit." in text
    assert f"\nPolicy file: {TRAINED}\nIts SHA-256: {sha}\n" in text
    assert "\nCONTROL_STEP_S = 0.05\n" in text
    bare = micropython_module(export_model(load_policy(TRAINED)))
    assert "Policy file" not in bare and "CONTROL_STEP_S" not in bare
    assert not re.search(r"^None$", bare, re.MULTILINE)
    model = export_model(load_policy(TRAINED))
    with pytest.raises(ValueError) as refused:
        micropython_module(dataclasses.replace(model, inputs="bogus"))
    assert str(refused.value) == "policy.inputs = 'bogus' has no MicroPython expression"


def test_export_files_refuses_an_unknown_target_or_precision_listing_the_known():
    with pytest.raises(ValueError) as target:
        export_files(TRAINED, "rust")
    assert str(target.value) == "target must be one of c, micropython, json, got 'rust'"
    with pytest.raises(ValueError) as precision:
        export_files(TRAINED, "c", "half")
    assert str(precision.value) == "precision must be one of double, float, got 'half'"


def test_the_json_document_s_keys_and_test_vectors():
    text = export_files(TRAINED, "json")["proleg_controller.json"]
    assert text.startswith('{\n "format": "proleg-controller",\n "format_version": 1,\n')
    document = json.loads(text)
    policy_file = load_policy(TRAINED)
    model = export_model(policy_file)
    assert document["exported_by"] == f"proleg {__version__}"
    assert document["n_inputs"] == model.n_inputs and document["step"] == STEP
    assert document["source"]["policy_file"] == str(TRAINED)
    assert document["source"]["metadata"] == json.loads(json.dumps(policy_file.metadata))
    assert set(document["trained_with"]) == {"policy", "controller"}
    assert document["trained_with"]["policy"] == json.loads(
        json.dumps(dataclasses.asdict(policy_file.policy))
    )
    forces = synthetic_pad_forces(
        TEST_VECTOR_STEPS,
        model.n_pads,
        model.touch_threshold_n,
        model.window_steps,
        np.random.default_rng(0),
    )
    assert document["test_vectors"]["pad_forces_n"] == forces.tolist()
    assert json_document(model, policy_file)["test_vectors"]["pad_forces_n"] == forces.tolist()


def test_a_refusal_lists_what_the_export_covers():
    @dataclasses.dataclass
    class Options:
        required: int
        flag: bool = False

    with pytest.raises(ExportRefused) as none:
        check_covered("x", Options(required=3), {})
    assert str(none.value) == (
        "x.required = 3 is not covered by the export (it covers none); "
        "export this policy once the export learns it"
    )
    with pytest.raises(ExportRefused, match=re.escape("(it covers 1, 2)")):
        check_covered("x", Options(required=3), {"required": (1, 2)})
    check_covered("x", Options(required=2), {"required": (1, 2)})  # covered: no error


def test_a_weight_that_is_not_a_number_is_refused_by_its_place():
    policy_file = load_policy(TRAINED)
    weights = np.array(policy_file.weights)
    weights[1, 4] = np.nan
    with pytest.raises(ExportRefused) as refused:
        export_model(dataclasses.replace(policy_file, weights=weights))
    assert str(refused.value) == (
        "weights[1][4] = nan is not a finite number; an export writes finite weights only"
    )


#: SHA-256 of ``synthetic_pad_forces(120, 7, 0.5, 40, default_rng(0))``'s float64 bytes: the
#: JSON export's test vectors, which an implementation in another language checks itself
#: against; a change to them is a change of the file format and must be deliberate
#: (re-record with the expression above).
SYNTHETIC_SHA256 = "fb18d258d1e72831dae578977f51a44a84a8170172f214811d05f0932eb3f5af"


def _classes(force: np.ndarray, threshold_n: float) -> np.ndarray:
    """Each force's class: 0 nothing, 1 below Θ, 2 exactly Θ, 3 touching, -1 none of these."""
    scale = max(threshold_n, 0.1)
    kinds = np.full(force.shape, -1)
    kinds[force == 0.0] = 0
    kinds[(force > 0.0) & (force < 0.99 * threshold_n)] = 1
    kinds[force == threshold_n] = 2
    touching = (force >= threshold_n + 0.01 * scale) & (force < threshold_n + 4.0 * scale)
    kinds[touching] = 3
    return kinds


@pytest.mark.parametrize("threshold_n", [0.5, 0.05, 2.0])
def test_synthetic_forces_hold_every_kind_of_spell_and_nothing_else(threshold_n):
    window = 40
    force = synthetic_pad_forces(4000, 7, threshold_n, window, np.random.default_rng(3))
    kinds = _classes(force, threshold_n)
    assert (kinds >= 0).all(), "a force outside nothing / below / at / above Θ"
    assert set(np.unique(kinds)) == {0, 1, 2, 3}
    scale = max(threshold_n, 0.1)
    above = force[kinds == 3] - threshold_n
    assert above.min() < 0.05 * scale and above.max() > 3.9 * scale  # the whole (0.01, 4) s
    below = force[kinds == 1]
    assert below.max() > 0.95 * threshold_n
    for pad in range(7):  # spells alternate touching / free; each 1 to 2 kT + 2 steps long
        touching = kinds[:, pad] == 3
        edges = np.flatnonzero(np.diff(touching.astype(int))) + 1
        lengths = np.diff(np.concatenate([[0], edges, [len(touching)]]))
        assert lengths[:-1].max() <= 2 * (2 * window + 2)  # a free spell may be 2 of one kind
        assert lengths.min() >= 1
    starts = [bool(kinds[0, pad] == 3) for pad in range(7)]
    assert True in starts and False in starts  # a pad may start touching or not
    assert np.count_nonzero(force[0]) > 0  # the spells start at step 0


def test_the_json_test_vectors_are_the_recorded_ones():
    force = synthetic_pad_forces(120, 7, 0.5, 40, np.random.default_rng(0))
    assert hashlib.sha256(force.tobytes()).hexdigest() == SYNTHETIC_SHA256


def test_the_provenance_wraps_at_88_columns(model):
    """A "Trained with" text whose first break falls between 88 and 89 columns."""
    for n in range(1, 200):
        options = {"s": {f"k{i}": "x" * (1 + (i * n) % 7) for i in range(30)}}
        text = "Trained with: " + ", ".join(
            f"s.{key}={value!r}" for key, value in options["s"].items()
        )
        if textwrap.wrap(text, 88, subsequent_indent="  ") != textwrap.wrap(
            text, 89, subsequent_indent="  "
        ):
            break
    else:
        pytest.fail("no text found whose wrapping differs between 88 and 89 columns")
    wrapped = textwrap.wrap(text, 88, subsequent_indent="  ")
    written = header(dataclasses.replace(model, trained_with=options), "double")
    assert all(f" * {line}".rstrip() in written.splitlines() for line in wrapped)
