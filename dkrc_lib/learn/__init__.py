"""What is learned: the data (``transitions``), the DKRC lift (``dkrc``), the bilinear lifted model (``bilinear``), DDPG (``ddpg``), SB3 agents (``sb3``).

``nets`` holds the one MLP builder and torch's thread setting.
"""
