"""The shared option helpers of hairbot.commands.args."""

import json

import pytest

from hairbot.commands.args import json_object_option
from hairbot.errors import ConfigError


def test_json_object_option_reads_inline_json_and_files(tmp_path):
    inline = json_object_option(' {"grid": {"shape": [32, 32, 64]}}', "--config", "GenerateConfig fields")
    path = tmp_path / "c.json"
    path.write_text(json.dumps(inline))
    assert inline == {"grid": {"shape": [32, 32, 64]}}
    assert json_object_option(str(path), "--config", "GenerateConfig fields") == inline


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("missing.json", "--config 'missing.json': expected inline JSON or a JSON file of GenerateConfig fields"),
        ("{grid: 1}", "--config inline JSON: not valid JSON"),
    ],
)
def test_json_object_option_names_the_option_on_bad_input(text, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        json_object_option(text, "--config", "GenerateConfig fields")


def test_json_object_option_rejects_a_non_object_file(tmp_path):
    path = tmp_path / "list.json"
    path.write_text("[1, 2]")
    with pytest.raises(ConfigError, match=r"expected a JSON object of GenerateConfig fields, got list"):
        json_object_option(str(path), "--config", "GenerateConfig fields")
