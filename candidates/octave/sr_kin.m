function k = sr_kin(m, x)
% SR_KIN  Rotation matrices, their rates and partials, origins, angular velocities.
%   k = sr_kin(m, x), x = [theta; theta_dot] (36), theta = body 0 (q1 q2 q3), ..., body 5.
% Storage (MATLAB-friendly, body LAST, 1-based: body b is index b+1):
%   R(:,:,b+1) = R_b = R1(lam_b + q1) R2(q2) R3(q3)  (body -> N); R(:,:,7) = R1(lam_pelvis)
%   dRdq(:,:,k,b+1) = dR_b/dq_k;  dR(:,:,b+1) = sum_k dRdq_k * qdot_k
%   W(:,:,b+1): omega_b = W_b * qdot_b  (columns e1, R1 e2, R1 R2 e3)
%   O(:,b+1), dO(:,b+1): origins, O_6 = 0, O_b = O_(b+1) + R_(b+1) [0; 0; L_(b+1)], L_6 = Lp
% Complex x is allowed (complex-step derivatives): only .' transposes are used.
x = x(:);
th = x(1:18); thd = x(19:36);
R = zeros(3, 3, 7); dR = zeros(3, 3, 7); dRdq = zeros(3, 3, 3, 6); W = zeros(3, 3, 6);
omega = zeros(3, 6);
e1 = [1; 0; 0]; e2 = [0; 1; 0]; e3 = [0; 0; 1];
for b = 1:6
  a = m.lam(b) + th(3*b-2); q2 = th(3*b-1); q3 = th(3*b);
  A1 = rot1(a); A2 = rot2(q2); A3 = rot3(q3);
  D1 = drot1(a); D2 = drot2(q2); D3 = drot3(q3);
  R(:, :, b) = A1 * A2 * A3;
  dRdq(:, :, 1, b) = D1 * A2 * A3;
  dRdq(:, :, 2, b) = A1 * D2 * A3;
  dRdq(:, :, 3, b) = A1 * A2 * D3;
  qd = thd(3*b-2:3*b);
  dR(:, :, b) = dRdq(:, :, 1, b) * qd(1) + dRdq(:, :, 2, b) * qd(2) + dRdq(:, :, 3, b) * qd(3);
  W(:, :, b) = [e1, A1 * e2, A1 * A2 * e3];
  omega(:, b) = W(:, :, b) * qd;
end
R(:, :, 7) = rot1(m.lam(7));
O = zeros(3, 7); dO = zeros(3, 7);
for b = 6:-1:1
  O(:, b) = O(:, b+1) + R(:, :, b+1) * [0; 0; m.Lfull(b+1)];
  dO(:, b) = dO(:, b+1) + dR(:, :, b+1) * [0; 0; m.Lfull(b+1)];
end
k = struct('R', R, 'dR', dR, 'dRdq', dRdq, 'W', W, 'omega', omega, 'O', O, 'dO', dO, ...
           'theta', th, 'thetad', thd);
end

function A = rot1(t)
A = [1 0 0; 0 cos(t) -sin(t); 0 sin(t) cos(t)];
end
function A = rot2(t)
A = [cos(t) 0 sin(t); 0 1 0; -sin(t) 0 cos(t)];
end
function A = rot3(t)
A = [cos(t) -sin(t) 0; sin(t) cos(t) 0; 0 0 1];
end
function A = drot1(t)
A = [0 0 0; 0 -sin(t) -cos(t); 0 cos(t) -sin(t)];
end
function A = drot2(t)
A = [-sin(t) 0 cos(t); 0 0 0; -cos(t) 0 -sin(t)];
end
function A = drot3(t)
A = [-sin(t) -cos(t) 0; cos(t) -sin(t) 0; 0 0 0];
end
