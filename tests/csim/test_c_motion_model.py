"""The stand-in's maze walk (firmware_bridge/c/standin/standin.c) agrees with the planner's
lattice (planner.maze.lattice):
fastest smooth and diagonal programs on generated mazes use every kind of turn and diagonal;
the stand-in runs them without a crash through the same poses, command by command."""

from export.program import compile_program
from firmware_bridge.links import open_link
from firmware_bridge.session import Session
from planner.maze.formats import save_maze
from planner.maze.generate import generate
from planner.maze.lattice import command_steps, start_pose
from planner.plan import plan

from csim_support import StandIn


def poses(program, maze):
    pose, out = start_pose(maze), []
    for command in program:
        steps, heading = command_steps(command, pose)
        x, y = pose[0] + sum(dx for dx, _ in steps), pose[1] + sum(dy for _, dy in steps)
        pose = (x, y, heading)
        out.append(pose)
    return out


def test_smooth_and_diagonal_programs_walk_the_same_lattice_in_c(tmp_path):
    kinds = set()
    for seed in range(3):
        maze = generate("perfect", 16, 16, seed=seed, contest=True)
        maze_path = tmp_path / f"maze{seed}.txt"
        save_maze(maze, maze_path)
        board = StandIn(tmp_path / f"board{seed}", pty=True, maze_path=maze_path,
                        args=("--ms-per-cell", "1", "--ms-per-turn", "1"))
        link = open_link(board.path)
        expected = []
        try:
            for profile in ("smooth", "diagonal"):
                program = plan(maze, "fastest", timing="kerikun-halfsize", profile=profile).program
                kinds |= {c.op.name for c in program}
                Session(link).stream(compile_program(program))
                expected += poses(program, maze)
        finally:
            link.close()
            board.stop()
        walked = [tuple(int(v) for v in f[1:]) for f in board.view.lines() if f[0] == "P"]
        assert len(expected) > 20 and walked == expected and not board.view.crashes
    assert {"V90_LEFT", "TURN135_RIGHT", "TURN45_LEFT", "DIAGONAL", "SEARCH90_LEFT", "TURN180_RIGHT"} <= kinds
