"""teamserver.records: the team server's value records are frozen dataclasses in all but
how they are built (compiled: a native constructor; plain Python: fields set once)."""

import copy
import dataclasses
import pickle

import pytest

from teamserver.observation import ObservedRobot, TeamCommand, TeamObservation
from teamserver.records import Record
from teamserver.vision import VisionFrame

ROBOT = ObservedRobot(1.0, -2.0, 0.5, vx=0.25, age=0.1, possession=True)
RECORDS = [
    ROBOT,
    TeamObservation(ROBOT, ROBOT, ObservedRobot(0.0, 0.0, 0.0), (ROBOT, ROBOT, ROBOT, ROBOT),
                    1, 2, 0.75),
    TeamCommand(0.5, 0.25, -1.0, kick="on_ball", kick_force=7, dribbler=True),
    VisionFrame(41, 1000, 1035, ((1.25, -0.5, 3.0), None), (0.5, 0.0)),
]


def _another(value: object) -> object:
    if isinstance(value, bool):
        return not value
    return value + 1.0 if isinstance(value, float) else None


@pytest.mark.parametrize("record", RECORDS, ids=lambda r: type(r).__name__)
def test_a_record_is_a_frozen_dataclass_to_its_users(record: Record) -> None:
    assert dataclasses.is_dataclass(record) and isinstance(record, Record)
    fields = [f.name for f in dataclasses.fields(record)]
    values = [getattr(record, name) for name in fields]
    twin = type(record)(*values)
    assert twin == record and hash(twin) == hash(record) and twin is not record
    assert dataclasses.astuple(twin) == dataclasses.astuple(record)
    assert repr(record).startswith(f"{type(record).__name__}({fields[0]}=")
    for name in fields:  # no field can be assigned, once built
        with pytest.raises(AttributeError):
            setattr(record, name, getattr(record, name))
    assert getattr(record, fields[0]) == values[0]
    other = _another(values[-1])  # of the field's type: compiled fields are typed
    last = dataclasses.replace(record, **{fields[-1]: other})
    assert getattr(last, fields[-1]) == other and last != record
    assert [getattr(last, name) for name in fields[:-1]] == values[:-1]
    for again in (pickle.loads(pickle.dumps(record)), copy.copy(record), copy.deepcopy(record)):
        assert again == record and type(again) is type(record)


def test_records_of_other_kinds_or_values_differ() -> None:
    assert ROBOT != ObservedRobot(1.0, -2.0, 0.5)  # the defaults differ from ROBOT's
    assert ObservedRobot(1.0, 2.0, 3.0) != TeamCommand(1.0, 2.0, 3.0)
    assert (ObservedRobot(1.0, 2.0, 3.0) == (1.0, 2.0, 3.0)) is False
    assert len({ObservedRobot(1.0, 2.0, 3.0), ObservedRobot(1.0, 2.0, 3.0)}) == 1
    assert TeamObservation(ROBOT, ROBOT, ROBOT, (ROBOT,) * 4, 0, 0, 1.0).since_restart == 5.0
