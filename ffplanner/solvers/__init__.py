"""The SQP and its QP backends."""
