"""``resolver arm FILE.urdf``: what the model makes of a URDF, or why it is not SRS."""

from __future__ import annotations

import urdf_helpers as uh

from resolver.tools.cli import main


def test_arm_prints_the_chain_and_its_constants(tmp_path, capsys):
    path = uh.write(tmp_path, "arm.urdf", uh.offset_rotated())
    assert main(["arm", str(path)]) == 0
    out = capsys.readouterr().out
    for part in (
        "j1 -> j2 -> j3",
        "d_se 0.42",
        "axis signs: +1, -1, +1",
        "zero offsets",
        "22.9183",
        "base transform: translation (0.5, -0.2, 0.8)",
        "speed",
        "scaled",
    ):
        assert part in out  # fmt: skip


def test_arm_picks_the_tip_link(tmp_path, capsys):
    text = uh.sia10f_like().replace(
        "</robot>",
        '<link name="cam"/><joint name="c" type="fixed"><parent link="link_7"/>'
        '<child link="cam"/></joint></robot>',
    )
    path = uh.write(tmp_path, "arm.urdf", text)
    assert main(["arm", str(path)]) == 2
    assert "several leaves" in capsys.readouterr().err
    assert main(["arm", str(path), "--tip-link", "cam"]) == 0
    assert "to 'cam'" in capsys.readouterr().out


def test_arm_explains_why_it_is_not_srs(tmp_path, capsys):
    path = uh.write(tmp_path, "panda.urdf", uh.panda_like())
    assert main(["arm", str(path)]) == 2
    captured = capsys.readouterr()
    assert "misses the upper arm" in captured.err and "82.5 mm" in captured.err
    assert "Traceback" not in captured.err
