"""Every default says where it comes from, and the thesis is credited only with what it
gives: its 10 cm cells, its 3x3 and 3x1 medians (3.4.1, 3.4.3), its servo's line, dead band
and PWM range (4.2, 4.2.2). The configuration reference is what the code says."""

from pathlib import Path

from pydantic import BaseModel

from drivable.config import PROVENANCE_KINDS, Config
from drivable.hardware import LaserModel, ServoModel
from drivable.reference import configuration_reference


def _fields():
    config = Config()
    yield from (("", name, f) for name, f in Config.model_fields.items())
    for section, value in config:
        if isinstance(value, BaseModel):
            yield from ((section, name, f) for name, f in type(value).model_fields.items())
    for model in (ServoModel, LaserModel):
        yield from ((model.__name__, name, f) for name, f in model.model_fields.items())


def _file_fields():
    """The robot file's and the rig file's keys (the user's required ones have no default)."""
    from drivable.bag.rig import Rig, RigJoint, RigSweeps, RigTiming
    from drivable.runtime.config import RobotFile

    models = [RobotFile, Rig, RigJoint, RigSweeps, RigTiming]
    models += [type(v) for _, v in RobotFile()]
    for model in models:
        for name, field in model.model_fields.items():
            if not field.is_required():
                yield model.__name__, name, field


def test_every_default_has_a_source_of_one_of_three_kinds():
    for section, name, field in (*_fields(), *_file_fields()):
        source = (field.json_schema_extra or {}).get("provenance", "")
        assert source.startswith(PROVENANCE_KINDS), (section, name, source)


def test_the_thesis_is_credited_only_with_what_it_gives():
    credited = {
        (section, name)
        for section, name, field in _fields()
        if field.json_schema_extra["provenance"].startswith("thesis")
    }
    assert credited == {
        ("grid", "cell_size"),
        ("prefilter", "median_3x3"),
        ("depth", "median_3x1"),
        ("ServoModel", "ticks_per_degree"),
        ("ServoModel", "pwm_min"),
        ("ServoModel", "pwm_max"),
        ("ServoModel", "deadband_ticks"),
    }


def test_the_configuration_reference_is_what_the_code_says():
    docs = Path(__file__).resolve().parents[1] / "docs" / "configuration.md"
    assert docs.read_text() == configuration_reference(), (
        "docs/configuration.md is stale: python -m drivable.reference > docs/configuration.md"
    )
