"""`gplc plot` pictures: trajectory figures of agent runs (to scale, with goals, leaders and
obstacles), System figures, GIF animations of both, and the refusals of bad input."""

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from gplc_sym import plots
from gplc_sym.cli import main
from gplc_sym.record import Layout, Samples
from gplc_sym.results import RunWriter, read_run

PNG, GIF = b"\x89PNG\r\n\x1a\n", b"GIF89a"
OBSTACLES = {"kind": ["circle", "rectangle"], "center": np.array([[0.0, 0.0], [9.0, -9.0]]),
             "half_size": np.array([[2.0, 2.0], [3.0, 1.0]])}


def agent_samples(position: np.ndarray, time: np.ndarray) -> Samples:
    n, agents, _ = position.shape
    velocity = np.gradient(position, time, axis=0)
    force = 5.0 * np.gradient(velocity, time, axis=0)
    flat = lambda a: a.reshape(n, 2 * agents)
    return Samples(time=time, q=flat(position), qd=flat(velocity), control_force=flat(force),
                   applied_force=np.zeros((n, 2 * agents)), energy=np.cumsum(np.abs(force).sum(axis=(1, 2))) * 0.01,
                   active_count=np.arange(n) % 3, regularized=(np.arange(n) % 17 == 0).astype(np.uint8),
                   dropped_count=np.zeros(n, int), value=np.zeros((n, 0)), multiplier=np.zeros((n, 0)),
                   active=np.zeros((n, 0), np.uint8))


def crossing(path: Path, formulation: str = "component-centralized", bend: float = 0.0, samples: int = 61,
             obstacles: dict | None = OBSTACLES, full: bool = True) -> Path:
    """Four agents crossing a square: 0, 2, 3 head for goals, 1 follows a virtual leader."""
    time = np.linspace(0.0, 6.0, samples)
    start = np.array([[-12.0, 0.0], [0.0, 12.0], [12.0, 0.0], [0.0, -12.0]])
    goal = -start
    s = (3 * (time / 6) ** 2 - 2 * (time / 6) ** 3)[:, None, None]
    position = start + s * (goal - start) + bend * np.sin(np.pi * s) * start[:, ::-1] * [1, -1] / 2
    circle = formulation.startswith("norm")
    parameters = {"duration": 6.0, "step": 0.01, "omega": 2.0, "zeta": 0.5, "mass": np.full(4, 10.0),
                  "buffer": np.full((4, 2), 1.5)}
    if full:
        goals = goal.copy()
        goals[1] = np.nan
        path_knots = np.zeros((4, 3, 3))  # (N, L, 3) knots (t, x, y); a goal is one knot, padded
        for a in range(4):
            path_knots[a] = [[0.0, *goal[a]], [1.0, *goal[a]], [2.0, *goal[a]]]
        path_knots[1] = [[0.0, 0.0, 12.0], [3.0, 4.0, 0.0], [6.0, 0.0, -12.0]]
        parameters.update(buffer_shape="circle" if circle else "rectangle", radius=np.full(4, 0.6), goal=goals,
                          goal_tolerance=np.full(4, 0.4), path=path_knots, has_target=np.ones(4))
    if obstacles is not None and circle:
        obstacles = {**obstacles, "kind": ["circle", "circle"]}
    with RunWriter(path, formulation=formulation, backend="python", scenario="", parameters=parameters,
                   layout=Layout.agents(4), obstacles=obstacles) as writer:
        writer.append(agent_samples(position, time))
    return path


def crowd(path: Path, n: int = 300) -> Path:
    time = np.linspace(0.0, 5.0, 41)
    side = int(np.ceil(np.sqrt(n)))
    start = np.array([(i % side, i // side) for i in range(n)], float) * 2.0
    position = start + (time / 5)[:, None, None] * (start[::-1] - start)
    with RunWriter(path, formulation="norm-decentralized", backend="fmu-cs", scenario="",
                   parameters={"duration": 5.0, "step": 0.01, "omega": 2.0, "zeta": 0.5, "mass": np.ones(n),
                               "buffer": np.full((n, 2), 0.5), "buffer_shape": "circle"},
                   layout=Layout.agents(n)) as writer:
        writer.append(agent_samples(position, time))
    return path


def pendulum(path: Path) -> Path:
    time = np.linspace(0.0, 2.0, 201)
    n = len(time)
    q = np.column_stack([np.sin(2 * time), -np.cos(2 * time)])
    samples = Samples(time=time, q=q, qd=np.gradient(q, time, axis=0), control_force=np.zeros((n, 2)),
                      applied_force=np.zeros((n, 2)), energy=1 - np.exp(-time), active_count=np.ones(n, int),
                      regularized=np.zeros(n, np.uint8), dropped_count=None,
                      value=0.01 * np.exp(-3 * time)[:, None], multiplier=np.exp(-time)[:, None],
                      active=np.ones((n, 1), np.uint8))
    with RunWriter(path, formulation="system:pendulum", backend="python", scenario="", parameters={"m": 1.0},
                   layout=Layout(2), constraint_names=["rod"]) as writer:
        writer.append(samples)
    return path


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("plots")
    return {"component": crossing(folder / "component.h5"),
            "norm": crossing(folder / "norm.h5", "norm-centralized", bend=0.4),
            "decentralized": crossing(folder / "decentralized.h5", "component-decentralized", bend=-0.3),
            "bare": crossing(folder / "bare.h5", obstacles=None, full=False),
            "crowd": crowd(folder / "crowd.h5"),
            "system": pendulum(folder / "pendulum.h5")}


@pytest.fixture(scope="module")
def component_figure(files):
    fig = plots.figure_of([read_run(files["component"])])
    fig.canvas.draw()
    yield fig
    plots.plt.close(fig)


def by_gid(fig, gid: str) -> list:
    return [artist for artist in fig.findobj(lambda a: a.get_gid() == gid)]


# -- figures -------------------------------------------------------------------------------


def test_png_of_an_agent_run(files, tmp_path, capsys):
    out = tmp_path / "run.png"
    assert main(["plot", str(files["component"]), "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    assert out.read_bytes()[:8] == PNG
    with Image.open(out) as image:
        assert image.format == "PNG" and 1200 <= image.width <= 2200 and 700 <= image.height <= 1600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.png"]


def test_the_plane_shows_obstacles_goals_leader_buffers_and_numbers(component_figure):
    fig = component_figure
    obstacles = by_gid(fig, "obstacle")
    assert sorted(type(p).__name__ for p in obstacles) == ["Circle", "Rectangle"]
    assert obstacles[0].get_facecolor()[:3] == pytest.approx((0.62,) * 3)
    goals = by_gid(fig, "goal")
    assert len(goals) == 1 and len(goals[0].get_offsets()) == 3  # agent 1 follows a leader instead
    np.testing.assert_allclose(sorted(map(tuple, goals[0].get_offsets())), [(-12, 0), (0, 12), (12, 0)])
    assert len(by_gid(fig, "goal-tolerance")[0].get_offsets()) == 3
    leader, = by_gid(fig, "leader-path")
    np.testing.assert_allclose(leader.get_segments()[0], [[0, 12], [4, 0], [0, -12]])
    assert len(by_gid(fig, "leader-knot")[0].get_offsets()) == 3
    assert sorted(t.get_text() for t in by_gid(fig, "agent-number")) == ["0", "1", "2", "3"]
    for gid in ("buffer-start", "buffer-end", "body-start", "body-end", "path"):
        shapes, = by_gid(fig, gid)
        assert len(shapes.get_paths() if gid in ("buffer-start", "buffer-end", "path") else shapes.get_offsets()) == 4
    main_axes = fig.axes[0]
    assert main_axes.get_aspect() == 1.0  # to scale
    x0, x1 = main_axes.get_xlim()
    y0, y1 = main_axes.get_ylim()
    assert x0 < -12 - 1.5 and x1 > 12 + 1.5 and y0 < -12 - 1.5 and y1 > 12 + 1.5  # buffers inside
    assert x1 - x0 < 60 and y1 - y0 < 60  # and not lost in a wide frame


def test_obstacle_is_grey_at_its_place_in_the_picture(component_figure):
    fig = component_figure
    ax = fig.axes[0]
    pixels = np.asarray(fig.canvas.buffer_rgba())
    height = pixels.shape[0]
    for center in ((1.2, 0.8), (10.5, -9.3)):  # inside each obstacle, off the paths
        x, y = ax.transData.transform(center)
        rgb = pixels[int(round(height - y)), int(round(x))][:3].astype(int)
        assert tuple(rgb) == pytest.approx((158, 158, 158), abs=3)  # OBSTACLE_FACE 0.62


def test_panels_are_labelled_and_the_legend_names_the_files(files):
    fig = plots.figure_of([read_run(files[k]) for k in ("component", "norm", "decentralized")])
    try:
        titles = [ax.get_title() for ax in fig.axes]
        assert any("work done by the control forces" in t for t in titles)
        assert any("control force" in t for t in titles) and any("clearance" in t for t in titles)
        legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
        assert any(t.startswith("component.h5: F2 component-centralized, python") for t in legend)
        assert any(t.startswith("norm.h5: F1 norm-centralized, python") for t in legend)
        assert any(t.startswith("decentralized.h5: F3") for t in legend)
        styles = {tuple(np.ravel(c.get_linestyle()[0][1] or ())) for c in by_gid(fig, "path")}
        assert len(by_gid(fig, "path")) == 3 and len(styles) == 3  # one line style per run
        for ax in fig.axes[1:4]:
            assert ax.get_ylabel().endswith("]") and ax.get_xlim()[1] == pytest.approx(6.0, rel=0.1)
    finally:
        plots.plt.close(fig)


@pytest.mark.parametrize("suffix, magic", [(".svg", b"<?xml"), (".pdf", b"%PDF")])
def test_several_runs_as_svg_and_pdf(files, tmp_path, suffix, magic):
    out = tmp_path / f"three{suffix}"
    assert main(["plot", str(files["component"]), str(files["norm"]), str(files["bare"]), "--out", str(out)]) == 0
    assert out.read_bytes().startswith(magic)


def test_an_old_file_without_navigation_keys(files):
    run = read_run(files["bare"])
    scene = plots.scene_of(run)
    assert scene.shape == "rectangle" and not scene.leaders and not scene.obstacles
    np.testing.assert_allclose(scene.radius, 0.75)  # half the smaller buffer extent
    np.testing.assert_allclose(scene.tolerance, 0.075)
    assert np.isnan(scene.goal).all()
    fig = plots.figure_of([run])
    try:
        assert not by_gid(fig, "obstacle") and not by_gid(fig, "goal") and len(by_gid(fig, "agent-number")) == 4
    finally:
        plots.plt.close(fig)


def test_many_agents_get_thin_paths_a_colour_scale_and_no_numbers(files):
    fig = plots.figure_of([read_run(files["crowd"])])
    try:
        assert not by_gid(fig, "agent-number")
        path, = by_gid(fig, "path")
        assert len(path.get_paths()) == 300 and path.get_linewidth()[0] < 1
        assert any(ax.get_ylabel() == "agent index" for ax in fig.axes)  # the colour bar
        colours = plots.agent_colours(300)
        assert len({tuple(c) for c in np.round(colours, 3)}) == 300
    finally:
        plots.plt.close(fig)


def test_colours_from_two_to_ten_thousand_agents():
    for n in (1, 2, 10, 11, 10_000):
        colours = plots.agent_colours(n)
        assert colours.shape == (n, 4) and np.all((0 <= colours) & (colours <= 1))
    assert len({tuple(c) for c in plots.agent_colours(10)}) == 10


def test_leader_target_moves_as_spec_7_says(files):
    scene = plots.scene_of(read_run(files["component"]))
    assert sorted(scene.leaders) == [1]
    np.testing.assert_allclose(scene.leader_at(1, -1.0), [0, 12])  # waits at the first knot
    np.testing.assert_allclose(scene.leader_at(1, 1.5), [2, 6])
    np.testing.assert_allclose(scene.leader_at(1, 60.0), [0, -12])  # and at the last
    np.testing.assert_allclose(scene.goal[0], [12, 0])  # a goal, one knot repeated: no leader


def test_system_run_figure(files, tmp_path):
    out = tmp_path / "system.png"
    assert main(["plot", str(files["system"]), "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == PNG


# -- animations ------------------------------------------------------------------------------


def frames_of(path: Path) -> tuple[int, tuple[int, int]]:
    with Image.open(path) as image:
        assert image.format == "GIF"
        return image.n_frames, image.size


def test_gif_of_an_agent_run(files, tmp_path):
    out = tmp_path / "run.gif"
    run = read_run(files["decentralized"])
    frames, fps = plots.gif_timing(run)
    assert frames == 61 and fps == 20  # every sample of this 6 s run, at most MAX_FRAMES
    assert main(["plot", str(files["decentralized"]), "--out", str(out)]) == 0
    assert out.read_bytes()[:6] == GIF
    count, (width, height) = frames_of(out)
    assert count == frames and 640 <= width <= 800 and 300 <= height <= 800
    assert out.stat().st_size < plots.MAX_GIF_BYTES
    with Image.open(out) as image:  # obstacles are drawn: the grey of the circle at the centre
        image.seek(0)
        rgb = np.asarray(image.convert("RGB"))
    grey = np.all(np.abs(rgb.astype(int) - 158) <= 3, axis=2)
    assert grey.sum() > 500


def test_gif_of_a_system_run(files, tmp_path):
    out = tmp_path / "system.gif"
    assert main(["plot", str(files["system"]), "--out", str(out)]) == 0
    count, (width, _) = frames_of(out)
    assert count == plots.gif_timing(read_run(files["system"]))[0] == 41 and width == 750


def test_animate_run_bounds_its_frames(files, tmp_path):
    run = read_run(files["crowd"])  # 41 samples
    assert frames_of(plots.animate_run(run, "crowd", tmp_path / "all.gif", 500, 10))[0] == 41
    run = read_run(files["norm"])
    assert frames_of(plots.animate_run(run, "F1 norm-centralized, ζ = 0.5", tmp_path / "few.gif", 8, 6))[0] == 8
    long = type("Long", (), {"time": np.linspace(0, 100, 5001)})()
    assert plots.gif_timing(long) == (plots.MAX_FRAMES, 20)


# -- bad input -------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["figure.jpg", "figure", "figure.gif.txt"])
def test_unknown_suffix_is_bad_input(files, tmp_path, capsys, name):
    assert main(["plot", str(files["component"]), "--out", str(tmp_path / name)]) == 2
    assert ".png" in capsys.readouterr().err and not (tmp_path / name).exists()


def test_a_folder_as_out_is_bad_input(files, tmp_path, capsys):
    folder = tmp_path / "pictures.gif"
    folder.mkdir()
    assert main(["plot", str(files["component"]), "--out", str(folder)]) == 2
    assert "folder" in capsys.readouterr().err and list(folder.iterdir()) == []


@pytest.mark.parametrize("suffix", [".png", ".gif"])
def test_an_existing_file_needs_force(files, tmp_path, capsys, suffix):
    out = tmp_path / f"old{suffix}"
    out.write_bytes(b"mine")
    assert main(["plot", str(files["bare"]), "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err and out.read_bytes() == b"mine"
    assert main(["plot", str(files["bare"]), "--out", str(out), "--force"]) == 0
    assert out.read_bytes()[:4] in (PNG[:4], GIF[:4])


def test_agent_and_system_runs_in_one_figure_is_bad_input(files, tmp_path, capsys):
    out = tmp_path / "mixed.png"
    assert main(["plot", str(files["component"]), str(files["system"]), "--out", str(out)]) == 2
    assert "pendulum.h5" in capsys.readouterr().err and not out.exists()


def test_an_animation_shows_one_run(files, tmp_path, capsys):
    assert main(["plot", str(files["component"]), str(files["norm"]), "--out", str(tmp_path / "two.gif")]) == 2
    assert "one run" in capsys.readouterr().err
