import torch
import vmas

torch.set_num_threads(1)
env = vmas.make_env("football", num_envs=1, device="cpu", continuous_actions=True, seed=0,
                    n_blue_agents=2, n_red_agents=2, ai_red_agents=False)
env.reset()
for _ in range(10):
    obs, rews, dones, info = env.step([env.get_random_action(a) for a in env.agents])
print("vmas ok:", vmas.__version__, "torch", torch.__version__, "agents", len(env.agents))
