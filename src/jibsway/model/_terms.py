"""Written by jibsway.model._terms_codegen from model/_generated.py. Do not edit."""

# fmt: off
# ruff: noqa
from .._jit import kernel


@kernel(force_inline=True)
def mass_and_bias(x, l, s1, c1, s2, c2, alpha_dot, x_dot, l_dot, theta1_dot, theta2_dot, m, Mt, J0, g):
    """model/_generated.py mass_and_bias on scalars: (M upper entries, h (5))."""
    t0 = x**2
    t1 = s1
    t2 = t1**2
    t3 = l**2*m
    t4 = t2*t3
    t5 = s2
    t6 = t5**2
    t7 = t3*t6
    t8 = c2
    t9 = t8*x
    t10 = l*t1
    t11 = m*t10
    t12 = m*t5
    t13 = l*t12
    t14 = -t13
    t15 = t12*x
    t16 = c1
    t17 = t16*t8
    t18 = t3*t5
    t19 = -t17*t18
    t20 = l*m
    t21 = t20*(t10 + t9)
    t22 = t1*t8
    t23 = m*t22
    t24 = t17*t20
    t25 = -t10*t12
    t26 = 2*alpha_dot
    t27 = t26*x_dot
    t28 = t27*x
    t29 = 2*l_dot
    t30 = t29*theta2_dot
    t31 = m*t9
    t32 = alpha_dot*t29
    t33 = t20*t32
    t34 = t2*t33
    t35 = theta2_dot**2
    t36 = l*t35
    t37 = t27*t8
    t38 = t1*t32
    t39 = t26*theta1_dot
    t40 = t16*t39
    t41 = t26*theta2_dot
    t42 = t10*t41
    t43 = t1*t40
    t44 = t5*t8
    t45 = t41*t44
    t46 = t29*theta1_dot
    t47 = 2*theta1_dot*theta2_dot
    t48 = t16*t47
    t49 = theta1_dot**2
    t50 = alpha_dot**2
    t51 = t50*x
    t52 = t10*t50
    t53 = m*t8
    t54 = t10*t53
    t55 = l*t49
    t56 = g*t16
    t57 = l*t50
    t58 = t2*t57
    t59 = t50*t9
    t60 = l*t16
    t61 = t39*t60
    M00 = J0 + Mt*t0 + m*t0 + 2*t11*t9 - t4*t6 + t4 + t7
    M01 = t14
    M02 = t15
    M03 = t19
    M04 = t21
    M11 = Mt + m
    M12 = t23
    M13 = t24
    M14 = t25
    M22 = m
    M33 = t3*(1 - t6)
    M44 = t3
    h0 = Mt*t28 + m*t28 + t11*t30 + t11*t37 - t13*t17*t46 - t15*t36 - t15*t42 + t18*t22*t49 + t20*t40*t9 + t3*t43 + t3*t45 + t30*t31 + t31*t38 + t33*t6 - t34*t6 + t34 - t4*t45 - t43*t7 + t48*t7
    h1 = -Mt*t51 + 2*l_dot*m*t16*t8*theta1_dot - m*t51 - t1*t12*t30 - t12*t32 - t13*t48 - t20*t41*t8 - t35*t54 - t49*t54 - t52*t53
    h2 = m*(2*alpha_dot*l*t16*t5*t8*theta1_dot + 2*alpha_dot*t5*x_dot + l*t2*t50*t6 + l*t49*t6 - t1*t59 - t36 - t42 - t55 - t56*t8 - t57*t6 - t58)
    h3 = t20*(2*alpha_dot*l*t16*t6*theta2_dot + g*t1*t8 + l*t1*t16*t50*t6 - l*t44*t47 + 2*l_dot*theta1_dot - t16*t52 - t16*t59 - t17*t32*t5 - t41*t60 - t46*t6)
    h4 = t20*(t1*t5*t51 + t30 + t37 + t38 + t44*t55 - t44*t57 + t44*t58 + t5*t56 - t6*t61 + t61)
    return (M00, M01, M02, M03, M04, M11, M12, M13, M14, M22, M33, M44, h0, h1, h2, h3, h4)
