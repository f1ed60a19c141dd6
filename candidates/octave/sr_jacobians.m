function [Jo, Jc, Jw] = sr_jacobians(m, k)
% SR_JACOBIANS  Jacobians of the body origins, centres of mass and angular velocities.
%   Jo(:,:,b+1) = d O_b / d theta (3 x 18): body j below b (j > b, j <= 5) contributes
%                 dR_j/dq_k [0; 0; L_j] in its columns 3j+1..3j+3 (O_b = O_j + ... + R_j L_j e3).
%   Jc(:,:,b+1) = d com_b / d theta = Jo plus dR_b/dq_k com_b in body b's own columns.
%   Jw(:,:,b+1) = d omega_b / d theta_dot = W_b in body b's own columns.
% Velocities: dO_b/dt = Jo theta_dot, v_com = Jc theta_dot, omega_b = Jw theta_dot.
Jo = zeros(3, 18, 6); Jc = zeros(3, 18, 6); Jw = zeros(3, 18, 6);
for b = 1:6
  for j = b+1:6
    for q = 1:3
      Jo(:, 3*(j-1)+q, b) = k.dRdq(:, :, q, j) * [0; 0; m.Lfull(j)];
    end
  end
  Jc(:, :, b) = Jo(:, :, b);
  for q = 1:3
    Jc(:, 3*(b-1)+q, b) = Jc(:, 3*(b-1)+q, b) + k.dRdq(:, :, q, b) * m.com(:, b);
  end
  Jw(:, 3*b-2:3*b, b) = k.W(:, :, b);
end
end
