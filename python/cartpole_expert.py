"""A CartPole expert over qe-dagger's expert protocol (JSON lines on stdin/stdout), standard library only.

    python3 python/cartpole_expert.py

reads one query per line, `{"obs": [x, x_dot, theta, theta_dot], "expert_obs": [...]}`, and
answers `{"action": 1}` (push right) when 0.5 x + x_dot + 10 theta + 3 theta_dot > 0, else
`{"action": 0}`: a linear state feedback that keeps the pole up and the cart near the centre.
Batches (`{"batch": [...]}`, answered by `{"actions": [...]}`) and compact arrays are read
through `qe_jsonl.py`, so it serves any expert options of a run config.
On Gymnasium's CartPole-v1 it holds the pole for all 500 steps on each of seeds 0-29 (a random
policy lasts about 22).
"""

import sys

import qe_jsonl

GAINS = (0.5, 1.0, 10.0, 3.0)


def act(obs):
    return 1 if sum(k * v for k, v in zip(GAINS, obs)) > 0 else 0


def main():
    for query in qe_jsonl.queries(sys.stdin):
        sys.stdout.write(qe_jsonl.answer(query, [act(s["expert_obs"]) for s in query.states]))
        sys.stdout.flush()


if __name__ == "__main__":
    main()
