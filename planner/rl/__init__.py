"""Reinforcement learning on the shared Command vocabulary and TimingModel.

* :mod:`planner.rl.sim`: a batched numpy sim stepping B mazes at once (numpy only);
* :mod:`planner.rl.mazesets`: generated maze sets, curricula, timing domain randomisation;
* :mod:`planner.rl.tabular`: exact value iteration over (cell, heading) for one known maze;
* :mod:`planner.rl.policy`: the policy network (torch), observation layout, checkpoints;
* :mod:`planner.rl.ppo`: masked PPO in one file (torch), ``train(config) -> metrics``;
* :mod:`planner.rl.evaluate`: roll a policy out and compare it with BFS and the fastest planner;
* :mod:`planner.rl.gym_env`: a ``gymnasium.Env`` over the same sim (gymnasium).

torch and gymnasium are imported only inside the modules that need them, so importing
this package (and ``planner``) stays light.
"""
