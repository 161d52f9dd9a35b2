"""Print the episodes of experiment evaluation files (``OUT/evals/NAME.json`` of ``fisher reproduce``).

Usage: python tools/eval_episodes.py FILE...

One line per file (label, condition, filter, the episodes' mean E(min-d), danger time, endings),
then one line per episode: layout seed, E(min-distance) /m, consistency, nearest obstacle /m,
danger time /s, steps and ending.  A collision is marked an obstacle's where the nearest obstacle
came within 0.05 m, else another AUV's.
"""
import json
import sys
from collections import Counter

OBSTACLE_CONTACT_M = 0.05


def ending(e) -> str:
    if e["ending"] != "collision":
        return e["ending"]
    return "collision (obstacle)" if e["min_obstacle_distance"] <= OBSTACLE_CONTACT_M else "collision (AUV-AUV)"


def main(paths) -> None:
    if not paths:
        sys.exit(__doc__)
    for path in paths:
        with open(path) as f:
            doc = json.load(f)
        spec, eps = doc["spec"], doc["episodes"]
        ends = Counter(ending(e) for e in eps)
        mean = sum(e["min_distance_mean"] for e in eps) / len(eps)
        danger = sum(e["danger_time_s"] for e in eps) / len(eps)
        print(f"{path}\n  {spec['label']} | N = {spec['n_agents']} | {spec['condition']}"
              f"{' | CBF filter' if spec['safety_filter'] else ''}: E(min-d) {mean:.2f} m, danger {danger:.2f} s, "
              + ", ".join(f"{k} {v}" for k, v in sorted(ends.items())))
        for e in eps:
            print(f"    {e['seed']}: {e['min_distance_mean']:6.2f} m  consistency {e['consistency_mean']:7.2f}  "
                  f"obstacle {e['min_obstacle_distance']:5.2f} m  danger {e['danger_time_s']:6.2f} s  "
                  f"{e['steps']} steps, {ending(e)}")


if __name__ == "__main__":
    main(sys.argv[1:])
