from ec2c_gym.teleop.base import ScriptedOperator


class WipeOperator(ScriptedOperator):
    pass
