"""What is learned: the data, the DKRC lift, the bilinear lifted model, DDPG, SB3 agents (see the README's table "The library" for what each module holds)."""
