"""The pure signing core: encoding, Ed25519 keys and key files, replay window
(qf_core.signing)."""

from __future__ import annotations

import stat
from pathlib import Path

import pytest

from qf_core.signing import (
    KEY_BYTES,
    SIGNATURE_BYTES,
    UNSIGNED,
    Claim,
    Gate,
    KeyFileError,
    Keyring,
    ReplayWindow,
    Signed,
    Signer,
    agent_holder,
    canonical_bytes,
    message_encoding,
    message_tree,
    new_session,
    node_keys,
    read_public_key,
    read_signer,
    write_key_pair,
    write_run_keys,
)
from qf_core.vocabulary import Refusal

STATION = "formation1/ground_station"
SIGNER = Signer(bytes(range(KEY_BYTES)))
AGENT = Signer(bytes(range(1, KEY_BYTES + 1)))
KEYRING = Keyring({STATION: SIGNER.public_key, "quad2": AGENT.public_key})
FIELDS = {"header": {"stamp": {"sec": 100, "nanosec": 5}, "frame_id": "world"},
          "formation": 1, "station": "formation1/ground_station", "seq": 7, "phase": "track",
          "mission_time": 12.5, "position": {"x": 1.0, "y": -2.0, "z": 10.0}, "yaw": 0.25,
          "session": 2**63 + 5, "flag": True}
WINDOW = 2.0


def _leaves(tree: object, path: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    if isinstance(tree, dict):
        return [p for k, v in tree.items() for p in _leaves(v, (*path, k))]
    return [path]


def _changed(tree: dict, path: tuple[str, ...]) -> dict:
    out = dict(tree)
    head, *rest = path
    if rest:
        out[head] = _changed(out[head], tuple(rest))
        return out
    value = out[head]
    if isinstance(value, bool):
        out[head] = not value
    elif isinstance(value, (int, float)):
        out[head] = value + 1
    else:
        out[head] = value + "x"
    return out


def test_a_signed_tree_verifies_with_the_signer_public_key() -> None:
    signature = SIGNER.sign("VirtualLeaderCommand", FIELDS)
    assert len(signature) == SIGNATURE_BYTES == 64
    assert KEYRING.check(STATION, "VirtualLeaderCommand", FIELDS, signature) is None
    assert KEYRING.holders == {STATION, "quad2"}


@pytest.mark.parametrize("path", _leaves(FIELDS), ids=".".join)
def test_changing_any_field_breaks_the_signature(path: tuple[str, ...]) -> None:
    signature = SIGNER.sign("VirtualLeaderCommand", FIELDS)
    tampered = _changed(FIELDS, path)
    assert KEYRING.check(STATION, "VirtualLeaderCommand", tampered, signature) \
        == Refusal.BAD_SIGNATURE


def test_a_wrong_key_another_holder_or_message_type_does_not_verify() -> None:
    signature = SIGNER.sign("VirtualLeaderCommand", FIELDS)
    wrong = Keyring({STATION: AGENT.public_key})
    assert wrong.check(STATION, "VirtualLeaderCommand", FIELDS, signature) \
        == Refusal.BAD_SIGNATURE
    assert KEYRING.check("quad2", "VirtualLeaderCommand", FIELDS, signature) \
        == Refusal.BAD_SIGNATURE
    assert KEYRING.check(STATION, "GroundStationStatus", FIELDS, signature) \
        == Refusal.BAD_SIGNATURE
    assert KEYRING.check(STATION, "VirtualLeaderCommand", FIELDS, signature[:32]) \
        == Refusal.BAD_SIGNATURE  # a signature of the HMAC's length


def test_an_agent_key_cannot_sign_as_the_station() -> None:
    signature = AGENT.sign("VirtualLeaderCommand", FIELDS)  # FIELDS name the station
    assert KEYRING.check(STATION, "VirtualLeaderCommand", FIELDS, signature) \
        == Refusal.BAD_SIGNATURE
    assert KEYRING.check("quad2", "VirtualLeaderCommand", FIELDS, signature) is None


def test_a_holder_the_keyring_does_not_know_is_refused() -> None:
    signature = SIGNER.sign("VirtualLeaderCommand", FIELDS)
    assert KEYRING.check("formation9/ground_station", "VirtualLeaderCommand", FIELDS,
                         signature) == Refusal.BAD_SIGNATURE


def test_an_all_zero_signature_counts_as_unsigned() -> None:
    assert KEYRING.check(STATION, "VirtualLeaderCommand", FIELDS, UNSIGNED) == Refusal.UNSIGNED


def test_encoding_tells_types_and_boundaries_apart() -> None:
    assert canonical_bytes("K", {"a": 1}) != canonical_bytes("K", {"a": 1.0})
    assert canonical_bytes("K", {"a": 1}) != canonical_bytes("K", {"a": True})
    assert canonical_bytes("K", {"a": "bc"}) != canonical_bytes("K", {"ab": "c"})
    assert canonical_bytes("K", {"a": [1, 2]}) != canonical_bytes("K", {"a": [[1], 2]})


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_key_files_one_private_file_per_holder_owner_only(tmp_path: Path) -> None:
    keys = write_run_keys(tmp_path / "keys", (STATION, agent_holder(2)))
    assert _mode(keys.folder) == 0o700
    private = keys.private(STATION)
    assert private.name == "formation1_ground_station.key" and _mode(private) == 0o600
    assert keys.private("quad2").name == "quad2.key" and _mode(keys.private("quad2")) == 0o600
    assert sorted(p.name for p in keys.public.iterdir()) \
        == ["formation1_ground_station.pub", "quad2.pub"]
    assert _mode(keys.public_key("quad2")) == 0o644
    assert sorted(p.name for p in keys.folder.iterdir() if p.is_file()) \
        == ["formation1_ground_station.key", "quad2.key"]  # no private key outside them
    signer = read_signer(private)
    assert signer.public_key == read_public_key(keys.public_key(STATION))
    assert signer.public_key != read_signer(keys.private("quad2")).public_key
    with pytest.raises(FileExistsError):
        write_key_pair(keys, "quad2")
    with pytest.raises(FileExistsError):
        write_run_keys(tmp_path / "keys", (STATION,))
    write_key_pair(keys, "quad9")  # a quadcopter taken in during the run
    assert _mode(keys.private("quad9")) == 0o600


def test_key_files_too_open_missing_or_short_are_refused(tmp_path: Path) -> None:
    keys = write_run_keys(tmp_path / "keys", (STATION,))
    keys.private(STATION).chmod(0o640)
    with pytest.raises(KeyFileError, match="expected mode 0600"):
        read_signer(keys.private(STATION))
    keys.public_key(STATION).chmod(0o666)  # anyone could put their own key there
    with pytest.raises(KeyFileError, match="public key file .* expected mode 0644"):
        read_public_key(keys.public_key(STATION))
    with pytest.raises(KeyFileError, match="cannot be read"):
        read_signer(tmp_path / "missing.key")
    path = tmp_path / "short.key"
    path.write_text("abcd\n")
    path.chmod(0o600)
    with pytest.raises(KeyFileError, match="expected 32 bytes"):
        read_signer(path)


def test_a_node_reads_its_own_key_and_only_the_public_keys_it_trusts(tmp_path: Path) -> None:
    keys = write_run_keys(tmp_path / "keys", (STATION, "quad1", "quad2", "quad3"))
    loaded = node_keys(str(keys.private("quad1")), str(keys.public), (STATION, "quad2"),
                       True, "quad1")
    assert loaded is not None
    signer, keyring = loaded
    assert signer.public_key == read_public_key(keys.public_key("quad1"))
    assert keyring.holders == {STATION, "quad2"}
    assert node_keys("", "", (), False, "quad1") is None
    with pytest.raises(KeyFileError, match="quad1: no public_keys given"):
        node_keys(str(keys.private("quad1")), "", (), True, "quad1")
    with pytest.raises(KeyFileError, match="quad7.pub: cannot be read"):
        node_keys(str(keys.private("quad1")), str(keys.public), ("quad7",), True, "quad1")


def test_sessions_are_random_and_never_zero() -> None:
    sessions = {new_session() for _ in range(100)}
    assert len(sessions) == 100 and 0 not in sessions


def test_the_window_refuses_a_replay_and_an_older_seq_of_the_session() -> None:
    window = ReplayWindow(WINDOW)
    assert window.admit(Claim(STATION, 9, 5, 100.0), 100.1) is None
    assert window.admit(Claim(STATION, 9, 5, 100.0), 100.2) == Refusal.REPLAYED
    assert window.admit(Claim(STATION, 9, 4, 100.05), 100.2) == Refusal.REPLAYED
    assert window.admit(Claim(STATION, 9, 6, 100.1), 100.2) is None


def test_the_window_refuses_stamps_outside_it_either_way() -> None:
    window = ReplayWindow(WINDOW)
    assert window.admit(Claim(STATION, 9, 1, 100.0), 102.5) == Refusal.OUT_OF_WINDOW
    assert window.admit(Claim(STATION, 9, 1, 105.0), 102.5) == Refusal.OUT_OF_WINDOW
    assert window.admit(Claim(STATION, 9, 1, float("nan")), 102.5) == Refusal.OUT_OF_WINDOW
    assert window.admit(Claim(STATION, 9, 1, 101.0), 102.5) is None


def test_a_new_session_is_accepted_despite_a_lower_seq() -> None:
    window = ReplayWindow(WINDOW)
    assert window.admit(Claim(STATION, 9, 10**6, 100.0), 100.0) is None
    assert window.admit(Claim(STATION, 11, 1, 100.5), 100.5) is None  # the restarted station
    assert window.admit(Claim(STATION, 11, 2, 100.55), 100.6) is None


def test_an_old_session_after_a_new_one_is_refused() -> None:
    window = ReplayWindow(WINDOW)
    assert window.admit(Claim(STATION, 9, 50, 100.0), 100.0) is None
    assert window.admit(Claim(STATION, 11, 1, 100.5), 100.5) is None
    assert window.admit(Claim(STATION, 9, 51, 100.6), 100.6) == Refusal.REPLAYED
    # a session never seen but stamped before what was accepted is no restart either
    assert window.admit(Claim(STATION, 13, 1, 100.4), 100.6) == Refusal.REPLAYED


def test_stations_have_their_own_sessions() -> None:
    window = ReplayWindow(WINDOW)
    assert window.admit(Claim(STATION, 9, 50, 100.0), 100.0) is None
    assert window.admit(Claim("formation2/ground_station", 3, 1, 99.9), 100.0) is None
    assert window.admit(Claim(STATION, 9, 51, 100.1), 100.1) is None


def _message(signature: bytes, claim: Claim) -> Signed:
    return Signed(claim.station, "K", FIELDS, signature, claim)


def test_the_gate_counts_each_reason_and_keeps_channels_apart() -> None:
    gate = Gate(KEYRING, WINDOW)
    signature = SIGNER.sign("K", FIELDS)
    claim = Claim(STATION, 1, 7, 100.0)
    assert gate.admit(_message(signature, claim), 100.0, "uplink") is None
    assert gate.admit(_message(signature, claim), 100.0, 2) is None  # the same, relayed
    assert gate.admit(_message(signature, claim), 100.0, "uplink") == Refusal.REPLAYED
    assert gate.admit(_message(UNSIGNED, claim), 100.0, "uplink") == Refusal.UNSIGNED
    assert gate.admit(_message(bytes(63) + b"\x01", claim), 100, 2) == Refusal.BAD_SIGNATURE
    late = Claim(STATION, 1, 8, 90.0)
    assert gate.admit(_message(signature, late), 100.0, 2) == Refusal.OUT_OF_WINDOW
    assert gate.counts == {Refusal.UNSIGNED: 1, Refusal.BAD_SIGNATURE: 1,
                           Refusal.REPLAYED: 1, Refusal.OUT_OF_WINDOW: 1}
    assert gate.refused == 4


def test_the_gate_logs_each_reason_at_most_once_a_second() -> None:
    gate = Gate(KEYRING, WINDOW)
    claim = Claim(STATION, 1, 7, 100.0)
    for _ in range(3):
        gate.admit(_message(UNSIGNED, claim), 100.0, "uplink")
    assert gate.should_log(Refusal.UNSIGNED, 100.0) == 3
    gate.admit(_message(UNSIGNED, claim), 100.2, "uplink")
    assert gate.should_log(Refusal.UNSIGNED, 100.2) == 0
    assert gate.should_log(Refusal.BAD_SIGNATURE, 100.2) == 0  # nothing refused for it
    assert gate.should_log(Refusal.UNSIGNED, 101.1) == 1


def test_a_gate_without_key_lets_everything_through() -> None:
    gate = Gate(None, WINDOW)
    assert not gate.enabled
    assert gate.admit(_message(UNSIGNED, Claim(STATION, 0, 0, 0.0)), 100.0, "u") is None


def test_refusals_after_a_line_are_reported_a_period_later_with_the_claimed_station() -> None:
    gate = Gate(KEYRING, WINDOW)
    claim = Claim(STATION, 1, 7, 100.0)
    gate.admit(_message(UNSIGNED, claim), 100.0, "uplink")
    assert gate.due(100.0) == [(Refusal.UNSIGNED, 1, STATION, "uplink")]
    gate.admit(_message(UNSIGNED, claim), 100.3, 2)
    gate.admit(_message(UNSIGNED, claim), 100.4, 2)
    assert gate.due(100.5) == []
    assert gate.due(101.0) == [(Refusal.UNSIGNED, 2, STATION, 2)]
    assert gate.due(102.5) == []


def _random_messages(seed: int) -> list[tuple[object, tuple[str, ...]]]:
    """The three signed message types with random contents, and the field each excludes."""
    import random

    from geometry_msgs.msg import Point

    from qf_interfaces.msg import CommandRelay, GroundStationStatus, VirtualLeaderCommand

    rng = random.Random(seed)

    def text() -> str:
        return "".join(rng.choice("abcé/_ 1\u00fc") for _ in range(rng.randrange(12)))

    def number() -> float:
        return rng.choice([0.0, -0.0, 1e300, -1e-300, float("nan"), float("inf"),
                           rng.uniform(-1e3, 1e3)])

    def points() -> list[Point]:
        return [Point(x=number(), y=number(), z=number()) for _ in range(rng.randrange(5))]

    command = VirtualLeaderCommand(
        formation=rng.randrange(2**32), station=text(), seq=rng.randrange(2**64),
        phase=text(), mission_time=number(), yaw=number(), shape=text(), offsets=points(),
        members=[rng.randrange(2**32) for _ in range(rng.randrange(6))],
        session=rng.randrange(2**64))
    command.header.stamp.sec = rng.randrange(-2**31, 2**31)
    command.header.frame_id = text()
    command.position.x, command.velocity.y, command.acceleration.z = number(), number(), number()
    command.signature = [rng.randrange(256) for _ in range(SIGNATURE_BYTES)]
    relay = CommandRelay(relayed_by=rng.randrange(2**32), command=command)
    relay.relayer_position.z = number()
    heartbeat = GroundStationStatus(
        station=text(), covering=[rng.randrange(9) for _ in range(rng.randrange(3))],
        covering_mission_time=[number() for _ in range(rng.randrange(3))],
        altitude_hold=rng.random() < 0.5, note=text(), offsets=points(),
        seq=rng.randrange(2**64))
    return [(command, ("signature",)), (command, ()), (relay, ("relayer_signature",)),
            (heartbeat, ("signature",))]


@pytest.mark.parametrize("seed", range(20))
def test_the_compiled_encoding_is_the_tree_encoding_byte_for_byte(seed: int) -> None:
    """What nodes sign (message_encoding) is what the reference (message_tree) encodes."""
    for message, exclude in _random_messages(seed):
        assert (canonical_bytes("K", message_encoding(message, exclude))
                == canonical_bytes("K", message_tree(message, exclude))), (message, exclude)


def test_a_signature_over_the_compiled_encoding_verifies_over_the_tree() -> None:
    message, exclude = _random_messages(0)[0]
    signature = SIGNER.sign("VirtualLeaderCommand", message_encoding(message, exclude))
    assert KEYRING.check(STATION, "VirtualLeaderCommand", message_tree(message, exclude),
                         signature) is None
