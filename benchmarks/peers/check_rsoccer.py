import gym
import rsoccer_gym  # noqa: F401  (registers VSS-v0 with gym 0.26)

env = gym.make("VSS-v0", apply_api_compatibility=True, disable_env_checker=True)
env.reset()  # a seed at reset calls VSSEnv.seed, which rSoccer lacks
env.action_space.seed(0)
for _ in range(10):
    out = env.step(env.action_space.sample())
print("rsoccer ok: step returned", len(out), "items; time_step", env.unwrapped.env.time_step)
