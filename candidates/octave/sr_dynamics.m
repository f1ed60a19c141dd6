function d = sr_dynamics(m, x)
% SR_DYNAMICS  Mass matrix, gravity and Coriolis/centrifugal vectors, partial velocities.
%   d = sr_dynamics(m, x): Mm (18x18), Gm (18x1), Cm (18x1) with Mm theta_dd + Cm + Gm = Q,
%   Gl, Gr (108 x 3, row 18 b + i (0-based) = d v_(O_b)/d theta_dot_i, d omega_b/d theta_dot_i),
%   and the kinematics k, Jacobians Jo, Jc, Jw (sr_jacobians) at x.
% Lagrange with KE = sum 1/2 m |v_com|^2 + 1/2 w' (R I R') w, PE = sum m g z_com:
%   Mm = sum_b m_b Jc' Jc + Jw' R_b I_b R_b' Jw;  Gm = dPE/dtheta = sum_b m_b g Jc(3,:)'
%   Cm = sum_b m_b Jc' a_b + Jw' (I_N alpha_b + w x (I_N w))  (Kane: the inertial forces at
%   theta_dd = 0), with the bias accelerations a_b = (dJc/dt) thd, alpha_b = (dJw/dt) thd taken
%   by one complex step along thd: dJ/dt thd = imag(J(theta + i h thd)) thd / h (exact to
%   round-off, no subtraction). This equals the Christoffel form of Lagrange's equations.
x = x(:);
th = x(1:18); thd = x(19:36);
k = sr_kin(m, x);
[Jo, Jc, Jw] = sr_jacobians(m, k);
h = 1e-20;
[~, Jcc, Jwc] = sr_jacobians(m, sr_kin(m, [th + 1i * h * thd; zeros(18, 1)]));
Mm = zeros(18); Gm = zeros(18, 1); Cm = zeros(18, 1);
for b = 1:6
  Rb = k.R(:, :, b);
  IN = Rb * diag(m.I(:, b)) * Rb.';
  Mm = Mm + m.mass(b) * (Jc(:, :, b).' * Jc(:, :, b)) + Jw(:, :, b).' * IN * Jw(:, :, b);
  Gm = Gm + m.mass(b) * m.g * Jc(3, :, b).';
  a = imag(Jcc(:, :, b)) * thd / h;
  al = imag(Jwc(:, :, b)) * thd / h;
  w = k.omega(:, b);
  Cm = Cm + m.mass(b) * Jc(:, :, b).' * a + Jw(:, :, b).' * (IN * al + cross(w, IN * w));
end
d.Mm = Mm; d.Gm = Gm; d.Cm = Cm; d.k = k; d.Jo = Jo; d.Jc = Jc; d.Jw = Jw;
d.Gl = zeros(108, 3); d.Gr = zeros(108, 3);
for b = 1:6
  d.Gl(18*(b-1)+(1:18), :) = Jo(:, :, b).';
  d.Gr(18*(b-1)+(1:18), :) = Jw(:, :, b).';
end
end
