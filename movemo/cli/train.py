"""``movemo train``: train an agent with a reward model (URM) or the BRF.

Examples:
    movemo train --model models/torcs.yaml --algo ddpg --steps 40000 -o runs/urm0
    movemo train --reward brf --opponents 1 --seed 3 -o runs/brf3
"""

from __future__ import annotations

import json

import click

from movemo.cli import fail_on_input_errors


@click.command("train")
@click.option("--model", "model_path", type=click.Path(exists=True, dir_okay=False),
              default="models/torcs.yaml", show_default=True,
              help="Reward model: issues the reward (URM) or is monitored passively (BRF).")
@click.option("--reward", type=click.Choice(["urm", "brf"]), default="urm", show_default=True,
              help="urm: the model's reward; brf: the benchmark reward function.")
@click.option("--algo", type=click.Choice(["ddpg", "td3", "sac"]), default="ddpg",
              show_default=True, help="SB3 algorithm (the paper used DDPG).")
@click.option("--env", "env_name", type=click.Choice(["racetrack", "racetrack-large", "racetrack-oval"]),
              default="racetrack", show_default=True,
              help="highway-env racetrack-v1, racetrack-large-v1 or racetrack-oval-v1.")
@click.option("--opponents", type=click.IntRange(min=0), default=0, show_default=True,
              help="highway-env other_vehicles (a maximum: one lead car plus random more).")
@click.option("--steps", type=click.IntRange(min=1), default=20_000, show_default=True,
              help="Env-step budget.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--n-envs", type=click.IntRange(min=1), default=1, show_default=True)
@click.option("--eval-every", type=click.IntRange(min=1), default=500, show_default=True,
              help="Env steps between evaluation episodes.")
@click.option("--laps", type=click.FloatRange(min=0, min_open=True), default=10.0,
              show_default=True, help="Laps an evaluation episode must complete cleanly.")
@click.option("--brf-units", type=click.Choice(["kmh", "ms"]), default="kmh", show_default=True,
              help="speedX unit in the BRF (kmh as gym_torcs).")
@click.option("-o", "--outdir", type=click.Path(file_okay=False), default=None,
              help="Checkpoints, agent.zip and result.json; an existing checkpoint resumes.")
@click.option("--no-resume", is_flag=True, help="Ignore an existing checkpoint in OUTDIR.")
@click.option("--allow-model-change", is_flag=True,
              help="Resume even if the model file changed since the checkpoint (recorded in the result).")
@click.option("--progress/--no-progress", default=True, show_default=True)
@click.option("--json", "as_json", is_flag=True, help="Print the whole result as JSON.")
@fail_on_input_errors
def train(model_path, reward, algo, env_name, opponents, steps, seed, n_envs, eval_every,
          laps, brf_units, outdir, no_resume, allow_model_change, progress, as_json):
    """Train until an evaluation episode drives LAPS laps cleanly, or STEPS run out.

    An existing checkpoint in OUTDIR resumes; a damaged one, one of another
    configuration or of a changed model file ends with ``file:line:col: message``
    and exit status 2.
    """
    import movemo
    from movemo.train.run import RunConfig, train_run

    movemo.load_model(model_path)  # bad model: file:line:col and exit 2, before torch loads
    config = RunConfig(reward=reward, model=model_path, algo=algo, env=env_name,
                       opponents=opponents, steps=steps, seed=seed, n_envs=n_envs,
                       eval_every=eval_every, laps=laps, brf_units=brf_units)
    result = train_run(config, outdir=outdir, progress=progress, resume=not no_resume,
                       allow_model_change=allow_model_change)
    if as_json:
        click.echo(json.dumps(result, indent=1))
    else:
        click.echo(format_result(result))


def format_result(result: dict) -> str:
    """A few lines: criterion, Table-I statistics, final evaluation."""
    c = result["config"]
    if result["reached"]:
        crit = (f"criterion ({c['laps']:g} clean laps) reached after "
                f"{result['steps_to_criterion']} steps, {result['episodes_to_criterion']} "
                f"episodes, {result['hours_to_criterion'] * 3600:.0f} s")
    else:
        crit = f"criterion ({c['laps']:g} clean laps) not reached in {result['steps_done']} steps"
    fe = result["final_eval"]
    changes = [f"note: resumed at step {c['step']} with a changed model file (sha256 "
               f"{c['from'][:12]}... -> {c['to'][:12]}...); the statistics mix both"
               for c in result.get("model_changes") or []]
    return "\n".join([*changes,
        f"{c['reward'].upper()} / {c['algo']} / opponents {c['opponents']} / seed {c['seed']}: {crit}",
        (f"training: {result['episodes']} episodes, CenterRoad {result['center_pct']:.1f} %, "
         f"Stuck {result['stuck_pct']:.1f} %, crashes {result['crashes']}, "
         f"off-road {result['off_road_episodes']}, mean speed {result['mean_speed']:.1f} km/h, "
         f"{result['steps_per_s']:.1f} steps/s"),
        (f"final evaluation: {fe['laps']:.2f} laps, return URM {fe['urm_return']:.2f}, "
         f"BRF {fe['brf_return']:.1f}"),
    ])
