"""The shipped Foxglove layout against a real paper_twin log: every message path names a topic of the
log and a field of that topic's schema, and its filters {field==value} select messages the log
really has (decoded with google.protobuf from the schemas the log carries, not with our decoder)."""

import json
import re

import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

from syncobs.cli import main
from syncobs.mcaplog.layout import SHIPPED_KINDS, event_kinds, foxglove_layout, shipped_layout

from helpers import run_shipped

_PATH = re.compile(r"(/[^.{]+)((?:\{[^}]*\})*)\.(\w+)")
_FILTER = re.compile(r'\{(\w+)==("([^"]*)"|[0-9.eE+-]+|true|false)\}')


@pytest.fixture(scope="module")
def paper_twin_log(tmp_path_factory):
    # 1 s of paper_twin (seed 0): the observer detects collisions and the open-loop simulation impacts
    return run_shipped("paper_twin", tmp_path_factory.mktemp("layout_paths"), 1.0, native=True)


def _messages(path):
    """Topic → (field names of its schema, the messages decoded by google.protobuf)."""
    out = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        classes = {}
        for cid, channel in summary.channels.items():
            schema = summary.schemas[channel.schema_id]
            pool = descriptor_pool.DescriptorPool()
            for file in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
                pool.Add(file)
            desc = pool.FindMessageTypeByName(schema.name)
            classes[cid] = message_factory.GetMessageClass(desc)
            out[channel.topic] = ({f.name for f in desc.fields}, [])
        topics = [ch.topic for ch in summary.channels.values() if not ch.topic.endswith("/block")]
        for _, channel, message in reader.iter_messages(topics=topics):
            out[channel.topic][1].append(classes[channel.id].FromString(message.data))
    return out


def _value(text, quoted):
    """The value of a filter: a quoted string, a Boolean or a number."""
    if text.startswith('"'):
        return quoted
    if text in ("true", "false"):
        return text == "true"
    return float(text)


def _paths(layout):
    return [p["value"] for panel in layout["configById"].values() for p in panel.get("paths", [])]


def test_every_path_of_the_shipped_layout_matches_messages_of_a_real_log(paper_twin_log):
    logged = _messages(paper_twin_log)
    layout = json.loads(shipped_layout().read_text(encoding="utf-8"))
    paths = _paths(layout)
    assert sum("/events" in p for p in paths) == 2
    for path in paths:
        m = _PATH.fullmatch(path)
        assert m, path
        topic, filters, field = m.groups()
        assert topic in logged, path
        fields, messages = logged[topic]
        assert field in fields, path
        conditions = [(name, _value(text, quoted)) for name, text, quoted in _FILTER.findall(filters)]
        assert len(conditions) == filters.count("{"), path
        for name, _ in conditions:
            assert name in fields, path
        matching = [msg for msg in messages if all(getattr(msg, name) == value for name, value in conditions)]
        assert matching, f"{path}: no message of {topic} in the log matches"
    assert layout["configById"]["RawMessages!events"]["topicPath"] in logged


def test_the_layout_command_finds_the_kinds_of_events_in_the_log(paper_twin_log, tmp_path):
    assert event_kinds(paper_twin_log) == {"replay": "impact", "observer": "collision", "simulation": "impact"}
    assert {k: v for k, v in event_kinds(paper_twin_log).items() if k in SHIPPED_KINDS} == SHIPPED_KINDS
    assert main(["layout", str(paper_twin_log), "--out", str(tmp_path / "l.json")]) == 0
    made = json.loads((tmp_path / "l.json").read_text(encoding="utf-8"))
    assert made == json.loads(shipped_layout().read_text(encoding="utf-8"))
    # an estimate without events (not in kinds) gets no event series rather than one that never matches
    plain = foxglove_layout("replay", ["observer", "simulation"])
    assert not any("/events" in p for p in _paths(plain))


def _shown(layout):
    """The topics the layout's panels read: the plotted message paths and the raw-message panels."""
    return ({_PATH.fullmatch(p).group(1) for p in _paths(layout)}
            | {panel["topicPath"] for panel in layout["configById"].values() if "topicPath" in panel})


def test_every_topic_of_a_real_log_has_a_panel_but_the_full_rate_blocks(paper_twin_log):
    # the blocks are for analysis (their views are plotted); a topic the log gains needs a panel or a place here
    logged = set(_messages(paper_twin_log))
    layout = json.loads(shipped_layout().read_text(encoding="utf-8"))
    shown = _shown(layout)
    omitted = {topic for topic in logged if topic.endswith("/block")}
    assert {"/events", "/health"} <= logged and omitted
    assert sorted(logged - omitted - shown) == []
    assert sorted(shown - logged) == [] and not shown & omitted
