"""hairbot.files.read_json_object: a command option's JSON object, inline or from a file."""

import json

import pytest

from hairbot.errors import ConfigError
from hairbot.files import read_json_object


def test_read_json_object_reads_inline_json_and_files(tmp_path):
    inline = read_json_object(' {"grid": {"shape": [32, 32, 64]}}', "--config", "GenerateConfig fields")
    path = tmp_path / "c.json"
    path.write_text(json.dumps(inline))
    assert inline == {"grid": {"shape": [32, 32, 64]}}
    assert read_json_object(str(path), "--config", "GenerateConfig fields") == inline


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("missing.json", "--config 'missing.json': expected inline JSON or a JSON file of GenerateConfig fields"),
        ("{grid: 1}", "--config inline JSON: not valid JSON"),
    ],
)
def test_read_json_object_names_the_option_on_bad_input(text, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        read_json_object(text, "--config", "GenerateConfig fields")


def test_read_json_object_rejects_a_non_object_file(tmp_path):
    path = tmp_path / "list.json"
    path.write_text("[1, 2]")
    with pytest.raises(ConfigError, match=r"expected a JSON object of GenerateConfig fields, got list"):
        read_json_object(str(path), "--config", "GenerateConfig fields")
